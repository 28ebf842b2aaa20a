//! `learner model-info`: parameter count and FLOPs per frame of a model, next to the
//! paper's own figure (its graph branch adds 0.12 GFLOPs to a ~4 GFLOP A3C, most of
//! which is the frozen ResNet-50 we replace with simulator features).

use crate::train::flags::{Preset, model_parser};
use anyhow::Result;
use clap::Args;
use learning::model::{ModelKind, flops_per_call, flops_per_frame};
use runtime::setup;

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
}

pub fn model_info(args: &ModelInfoArgs) -> Result<()> {
    let kind = args.model;
    let sizes = args.preset.sizes();
    let model = setup::build_model(
        kind,
        sizes,
        args.stop,
        &sim::world::WorldConfig::default(),
        &setup::Knowledge::builtin(sim::generator::DEFAULT_WORLD_SEED),
    )?;
    let dims = model.dims();
    let (fwd, bwd) = flops_per_frame(kind, dims, &sizes);
    let (fwd_call, bwd_call) = flops_per_call(kind, dims, &sizes);
    let node_width = if kind == ModelKind::TcGcn {
        format!(", G_t={}", sizes.node_hidden)
    } else {
        String::new()
    };
    println!(
        "model        {} ({:?} preset: E={}, G={}, H={}{node_width})",
        kind.slug(),
        args.preset,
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
    Ok(())
}
