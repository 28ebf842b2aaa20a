//! `learner model-info`: parameter count and FLOPs per frame of a model, next to the
//! paper's own figure (its graph branch adds 0.12 GFLOPs to a ~4 GFLOP A3C, most of
//! which is the frozen ResNet-50 we replace with simulator features).
//!
//! With `--run DIR` it describes that run's model instead and adds, from the run's
//! newest checkpoint (or `--checkpoint FILE`), how RMSProp moves each tensor: the
//! gradient scale it has seen against its ε, and the typical step relative to the
//! tensor's size ([`learning::optim::tensor_step_scales`]). A tensor whose gradients
//! sit far below ε learns at `lr / ε` SGD speed, the first thing to look at when a
//! branch of a model seems not to learn.

use crate::cli::model_parser;
use anyhow::{Context, Result};
use clap::Args;
use learning::model::{Model, ModelKind, ModelSizes, flops_per_call, flops_per_frame};
use learning::optim::tensor_step_scales;
use runtime::run_config::Preset;
use runtime::setup;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct ModelInfoArgs {
    /// Hidden widths.
    #[arg(long, value_enum, default_value_t = Preset::Compact)]
    pub preset: Preset,
    /// Network.
    #[arg(long, default_value_t = ModelKind::Gcn, value_parser = model_parser())]
    pub model: ModelKind,
    /// Size the policy head for the Stop action (5 actions instead of 4).
    #[arg(long)]
    pub stop: bool,
    /// Describe this run's model (its config.json replaces --preset, --model and
    /// --stop) and how RMSProp moves each of its tensors, from its newest checkpoint.
    #[arg(long, value_name = "DIR")]
    pub run: Option<PathBuf>,
    /// With --run: read this checkpoint instead of the newest.
    #[arg(long, value_name = "FILE", requires = "run")]
    pub checkpoint: Option<PathBuf>,
}

pub fn model_info(args: &ModelInfoArgs) -> Result<()> {
    if let Some(run_dir) = &args.run {
        return run_model_info(run_dir, args.checkpoint.as_deref());
    }
    let model = setup::build_model(
        args.model,
        args.preset.sizes(),
        args.stop,
        &sim::world::WorldConfig::default(),
        &setup::Knowledge::builtin(sim::generator::DEFAULT_WORLD_SEED),
    )?;
    print_model(&model, args.model, args.preset, &args.preset.sizes());
    Ok(())
}

/// `model-info --run`: the run's model, then RMSProp's per-tensor step scales.
fn run_model_info(run_dir: &Path, checkpoint: Option<&Path>) -> Result<()> {
    let crate::eval::command::RunCheckpoint {
        config,
        model,
        path,
        checkpoint: ckpt,
    } = crate::eval::command::read_run_checkpoint(run_dir, checkpoint)?;
    print_model(&model, config.model, config.preset, &config.sizes);
    let h = &config.hyperparameters;
    println!(
        "checkpoint   {} ({} frames, {} RMSProp steps; lr {:e}, eps {})",
        path.display(),
        ckpt.counters.frames,
        ckpt.optimizer_steps,
        config.learning_rate,
        h.rmsprop_eps
    );
    let scales = tensor_step_scales(
        model.layout(),
        &ckpt.params,
        &ckpt.optimizer_square_avg,
        config.learning_rate,
        h.rmsprop_eps,
    )
    .with_context(|| format!("checkpoint {} does not fit the run's model", path.display()))?;
    let width = scales
        .iter()
        .map(|s| s.name.len())
        .max()
        .unwrap_or(6)
        .max(6);
    println!();
    println!(
        "{:<width$} {:>8} {:>10} {:>10} {:>9} {:>9} {:>10}",
        "tensor", "size", "rms(w)", "rms(grad)", "<eps", "sqrt(v)/", "step/rms(w)"
    );
    println!(
        "{:<width$} {:>8} {:>10} {:>10} {:>9} {:>9} {:>10}",
        "", "", "", "", "", "(..+eps)", "at lr"
    );
    for s in &scales {
        println!(
            "{:<width$} {:>8} {:>10.3e} {:>10.3e} {:>8.1}% {:>9.3} {:>10.2e}",
            s.name,
            s.len,
            s.param_rms,
            s.grad_rms,
            100.0 * s.below_eps,
            s.normalisation,
            s.relative_step
        );
    }
    Ok(())
}

fn print_model(model: &Model<f32>, kind: ModelKind, preset: Preset, sizes: &ModelSizes) {
    let sizes = *sizes;
    let dims = model.dims();
    let (fwd, bwd) = flops_per_frame(kind, dims, &sizes);
    let (fwd_call, bwd_call) = flops_per_call(kind, dims, &sizes);
    let node_width = if kind.target_graph().is_some() {
        format!(", G_t={}", sizes.node_hidden)
    } else {
        String::new()
    };
    println!(
        "model        {} ({:?} preset: E={}, G={}, H={}{node_width})",
        kind.slug(),
        preset,
        sizes.embed,
        sizes.gcn_hidden,
        sizes.joint_hidden
    );
    println!(
        "inputs       visual {} (4 frames), detector readings {} ({} detectors x score, bearing sin/cos, distance), word vectors {}-d, {} nodes, {} actions",
        dims.visual_len,
        dims.detections_len(),
        dims.scores_len,
        dims.word_dim,
        dims.num_nodes,
        dims.num_actions
    );
    println!("parameters   {}", model.layout().len());
    println!(
        "FLOPs/frame  forward {:.3} M, backward {:.3} M",
        fwd as f64 / 1e6,
        bwd as f64 / 1e6
    );
    if kind.uses_graph() {
        let (a3c_fwd, _) = flops_per_frame(ModelKind::A3c, dims, &sizes);
        println!(
            "graph branch adds {:.4} GFLOPs per frame forward (paper: 0.12 over ~4 GFLOPs incl. ResNet-50)",
            (fwd - a3c_fwd) as f64 / 1e9
        );
        println!(
            "per call     forward {:.3} M, backward {:.3} M (node embeddings, shared by the batch)",
            fwd_call as f64 / 1e6,
            bwd_call as f64 / 1e6
        );
    }
}
