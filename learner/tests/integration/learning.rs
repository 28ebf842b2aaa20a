//! The learning test: the serial trainer actually learns to navigate.
//!
//! Kitchen, no Stop action, fixed seeds, a fixed budget of 100k frames, then the
//! trained policy and the random policy are evaluated on the same 400 fixed episodes
//! of the training scenes with known objects (the "seen scenes, known objects"
//! setting). Everything is seeded, so the outcome is deterministic for a given build.
//!
//! Margins, and why they are robust: with these settings the GCN reached SR 70-73%
//! and SPL 21.6-22.5% against the random policy's ~51% / ~12.5% over three seeds and
//! two environment counts (measured with `learner train --serial --lr 2e-3 --frames
//! 100000` then `learner eval --episodes 400`). We assert SR at least 10 points and
//! SPL at least 5 points above random: half the observed gap, and more than three
//! binomial standard deviations of a 400-episode SR (~2.5 points) away from both.
//! The learning rate is 2e-3 rather than the paper's 7e-4 because the budget is ~50x
//! shorter than a real run; with 7e-4 the GCN is still near random at 100k frames.
//! The margins were measured in world v1, so the test trains and evaluates there: it
//! checks the trainer, not the world (world v2 is harder by design).

use learner::eval::command::load_run;
use learner::eval::{self, EvalOptions, EvalProtocol, EvalSetting, ReportIdentity};
use learner::train::flags::{Preset, TrainArgs};
use learner::train::serial::train_serial;
use learning::loss::ReturnMode;
use learning::model::ModelKind;
use learning::model::Policy;
use runtime::setup;
use sim::RoomType;
use sim::graph::GraphVariant;
use sim::world::{WorldConfig, WorldVersion};

const FRAMES: u64 = 100_000;
const EPISODES: usize = 400;

fn train_args(model: ModelKind, run_dir: &std::path::Path) -> TrainArgs {
    TrainArgs {
        room: RoomType::Kitchen,
        model,
        preset: Preset::Compact,
        frames: FRAMES,
        envs: 16,
        rollout: 20,
        stop: false,
        seed: 1,
        world_seed: sim::generator::DEFAULT_WORLD_SEED,
        world: WorldVersion::V1,
        world_file: None,
        lr: 2e-3,
        start_curriculum_frames: 0,
        returns: ReturnMode::VTrace,
        hyperparameters: Default::default(),
        graph: GraphVariant::Mined,
        graph_file: None,
        word_vectors: None,
        scenes: None,
        run_dir: Some(run_dir.to_path_buf()),
        log_every: 1e9,
        learner_threads: 1,
        config: None,
        given: Default::default(),
    }
}

/// (SR, SPL) of `policy(params)` on the fixed seen/known episodes.
fn seen_known(policy: &Policy<f32>, params: &[f32]) -> (f64, f64) {
    let protocol = EvalProtocol {
        episodes: EPISODES,
        options: EvalOptions::default(),
        ..EvalProtocol::default()
    };
    let report = eval::evaluate_policy_settings(
        policy,
        params,
        RoomType::Kitchen,
        &[EvalSetting::PAPER[0]],
        &setup::env_config(false, &WorldConfig::v1()),
        &protocol,
        ReportIdentity::random(),
    )
    .unwrap();
    let result = &report.settings[0];
    (result.success_rate, result.spl)
}

fn check_learns(model: ModelKind, name: &str) {
    // The run directory, inside a directory removed when the guard drops (pass or fail).
    let tmp = tempfile::Builder::new()
        .prefix(&format!("priornav-learning-{name}-"))
        .tempdir()
        .unwrap();
    let run_dir = tmp.path().join("run");
    let cfg = train_args(model, &run_dir).resolve().unwrap();
    let summary = train_serial(&cfg, false, None).unwrap();
    assert!(summary.frames >= FRAMES);

    let run = load_run(&run_dir, None).unwrap();
    let (sr, spl) = seen_known(&run.policy, &run.params);
    let (random_sr, random_spl) = seen_known(&Policy::random(4), &[]);
    eprintln!("{name}: SR {sr:.3} SPL {spl:.3}; random SR {random_sr:.3} SPL {random_spl:.3}");
    assert!(
        sr >= random_sr + 0.10,
        "{name}: SR {sr:.3} vs random {random_sr:.3}"
    );
    assert!(
        spl >= random_spl + 0.05,
        "{name}: SPL {spl:.3} vs random {random_spl:.3}"
    );
}

#[test]
fn gcn_learns_to_navigate_kitchens_without_stop() {
    check_learns(ModelKind::Gcn, "gcn");
}

#[test]
fn a3c_learns_to_navigate_kitchens_without_stop() {
    check_learns(ModelKind::A3c, "a3c");
}
