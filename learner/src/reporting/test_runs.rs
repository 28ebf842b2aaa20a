//! Test fixtures of the reporting modules: results directories of fake runs with
//! reports whose numbers the tests can work out by hand.

use crate::eval::{EvalReport, EvalSetting, SettingResult};
use runtime::run_dir::RunDir;
use sim::RoomType;
use sim::catalog::names;
use sim::metrics::EpisodeRecord;
use std::path::Path;

/// A fresh results directory, removed when the guard drops (pass or fail).
pub(super) fn temp_dir(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("{name}-"))
        .tempdir()
        .unwrap()
}

/// A report whose every setting has `successes` successes out of 4 episodes, each
/// success in twice the shortest path (so SPL = SR / 2).
pub(super) fn report(method: &str, seed: Option<u64>, successes: usize) -> EvalReport {
    let settings = EvalSetting::PAPER
        .iter()
        .map(|&setting| {
            let records = (0..4)
                .map(|i| EpisodeRecord {
                    success: i < successes,
                    actions: 10,
                    shortest: 5,
                    target: names::Mug,
                    scene_index: 26,
                })
                .collect();
            SettingResult::from_records(setting, records)
        })
        .collect();
    EvalReport {
        room: RoomType::Kitchen,
        method: method.to_string(),
        seed,
        with_stop: false,
        frames_trained: seed.map(|_| 1000),
        eval_seed: 1,
        action_seed: 1,
        world_seed: 1,
        scene_files: None,
        settings,
        provenance: None,
    }
}

pub(super) fn write_run(results: &Path, name: &str, flags: &[&str], report: Option<&EvalReport>) {
    let dir = results.join("runs").join(name);
    std::fs::create_dir_all(&dir).unwrap();
    let run_dir = dir.display().to_string();
    let mut argv = vec!["train", "--run-dir", run_dir.as_str(), "--frames", "1000"];
    argv.extend_from_slice(flags);
    let cfg = crate::test_support::run_config(&argv);
    std::fs::write(
        RunDir::new(&dir).config_path(),
        serde_json::to_string_pretty(&cfg).unwrap(),
    )
    .unwrap();
    std::fs::write(
        RunDir::new(&dir).metrics_path(),
        format!(
            "{}\n{}\n",
            crate::metrics_csv::csv_header(),
            crate::metrics_csv::MetricsRow {
                wall_s: 90.0,
                frames: 1000,
                updates: 25,
                entropy: 1.0,
                ..Default::default()
            }
            .csv_line()
        ),
    )
    .unwrap();
    if let Some(report) = report {
        report.save(&RunDir::new(&dir).eval_report_path()).unwrap();
    }
}
