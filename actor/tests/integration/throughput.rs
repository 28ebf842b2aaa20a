//! Measurement, not a check (ignored by default): frames per second of one spawned
//! actor process streaming to a learner stand-in that only receives, validates and
//! drops, for the A3C and GCN compact models at E = 16, T = 20 (the defaults).
//!
//! ```text
//! cargo test --release -p actor --test integration throughput -- --ignored --nocapture
//! ```
//! `ACTOR_MEASURE_S` sets the measured seconds per model (default 15).

use crate::common;

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{FakeLearner, TestRun};
use learning::model::ModelKind;

/// Frames per second of one actor over `seconds`, counted from its first delivered
/// trajectory (startup excluded).
fn measure(model: ModelKind, seconds: f64) -> (f64, u64) {
    let run = TestRun::new(&format!("throughput-{}", model.slug()), model, 16, 20);
    let (expectation, weights, params) = common::expectations(&run.cfg);
    let mut learner = FakeLearner::new(&run.cfg, expectation, weights);
    learner.weights.publish(1, &params).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_actor"))
        .arg("--run-dir")
        .arg(&run.dir)
        .args(["--id", "0"])
        .stdout(Stdio::null())
        .stderr(Stdio::inherit())
        .spawn()
        .unwrap();
    let first = learner
        .receive_within(Duration::from_secs(120))
        .expect("no trajectory within 120 s");
    first.view().unwrap();
    drop(first);
    let start = Instant::now();
    let mut messages = 0u64;
    while start.elapsed().as_secs_f64() < seconds {
        if let Some(sample) = learner.receive_within(Duration::from_millis(100)) {
            sample.view().expect("valid trajectory");
            messages += 1;
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    let _ = child.kill();
    let _ = child.wait();
    let frames = messages * (run.cfg.envs * run.cfg.rollout) as u64;
    (frames as f64 / elapsed, messages)
}

#[test]
#[ignore = "measurement: run with --ignored --nocapture"]
fn measure_actor_frames_per_second() {
    let seconds: f64 = std::env::var("ACTOR_MEASURE_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(15.0);
    for model in [ModelKind::A3c, ModelKind::Gcn] {
        let (rate, messages) = measure(model, seconds);
        println!(
            "actor alone, {} compact, E = 16, T = 20: {rate:.0} frames/s ({messages} messages in {seconds} s)",
            model.slug()
        );
        assert!(messages > 0);
    }
}
