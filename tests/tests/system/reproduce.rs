//! `scripts/reproduce.sh` end to end on a tiny protocol (bathroom, GCN, one seed, a
//! 3,200-frame budget, 12 evaluation episodes): it trains, selects a checkpoint on
//! validation, evaluates, draws the curves and an episode, writes RESULTS.md; run
//! again it skips the finished run; with the evaluation removed it resumes the run
//! from its checkpoint and evaluates it again.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use system_tests::{binaries, workspace_root};

/// A directory removed when the guard drops, even when the test fails.
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn reproduce(root: &Path, extra: &[&str]) -> Output {
    let results = root.join("results");
    let results_md = root.join("RESULTS.md");
    let mut args: Vec<String> = [
        "--no-stop-rooms",
        "bathroom",
        "--stop-rooms",
        "",
        "--methods",
        "gcn",
        "--seeds",
        "1",
        "--frames",
        "3200",
        "--ablations",
        "no",
        "--jobs",
        "1",
        "--trainer",
        "serial",
        "--episodes",
        "3",
        "--picture-tries",
        "4",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend([
        "--results".to_string(),
        results.display().to_string(),
        "--results-md".to_string(),
        results_md.display().to_string(),
    ]);
    args.extend(extra.iter().map(|s| s.to_string()));
    Command::new("bash")
        .arg(workspace_root().join("scripts/reproduce.sh"))
        .args(&args)
        .env("LEARNER", &binaries().learner)
        .output()
        .expect("bash runs")
}

fn text(output: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

#[test]
fn the_protocol_script_trains_evaluates_reports_and_resumes() {
    let root =
        TempDir(std::env::temp_dir().join(format!("priornav-reproduce-{}", std::process::id())));
    let _ = std::fs::remove_dir_all(&root.0);
    std::fs::create_dir_all(&root.0).unwrap();
    let results = root.0.join("results");
    let run = results.join("runs/bathroom-gcn-s1");

    let first = reproduce(&root.0, &[]);
    let log = text(&first);
    assert!(first.status.success(), "{log}");
    assert!(log.contains("[train]  bathroom-gcn-s1"), "{log}");
    assert!(
        log.contains("[trainer] serial, 1 run(s) at a time (as asked)"),
        "{log}"
    );
    assert!(log.contains("[done]   bathroom-gcn-s1"), "{log}");
    for file in ["eval.json", "selection.json", "metrics.csv", "config.json"] {
        assert!(run.join(file).is_file(), "{file} missing\n{log}");
    }
    assert!(results.join("reports/random-bathroom.json").is_file());
    assert!(results.join("figures/curves-no-stop.png").is_file());
    let episode_pictures = std::fs::read_dir(results.join("figures"))
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_name()
                .to_string_lossy()
                .starts_with("episode-bathroom-")
        })
        .count();
    assert!(episode_pictures >= 1, "no episode picture\n{log}");
    let results_md = std::fs::read_to_string(root.0.join("RESULTS.md")).unwrap();
    let gcn_row = results_md
        .lines()
        .find(|l| l.starts_with("|  | GCN |"))
        .unwrap_or_else(|| panic!("no GCN row\n{results_md}"));
    // Kitchen, living room, bedroom not run; the bathroom cell has one seed's numbers.
    assert!(
        gcn_row.starts_with("|  | GCN | not run | not run | not run | ")
            && gcn_row.contains("(n=1)"),
        "{gcn_row}"
    );
    assert!(
        results_md.contains("figures/curves-no-stop.png"),
        "{results_md}"
    );

    // A finished run is skipped.
    let second = reproduce(&root.0, &[]);
    let log = text(&second);
    assert!(second.status.success(), "{log}");
    assert!(
        log.contains("[skip]   bathroom-gcn-s1 (evaluated)"),
        "{log}"
    );

    // A run with a checkpoint but no evaluation resumes and is evaluated again.
    std::fs::remove_file(run.join("eval.json")).unwrap();
    let third = reproduce(&root.0, &[]);
    let log = text(&third);
    assert!(third.status.success(), "{log}");
    assert!(log.contains("[resume] bathroom-gcn-s1"), "{log}");
    assert!(run.join("eval.json").is_file(), "{log}");
}

#[test]
fn the_protocol_script_rejects_bad_options_with_a_message() {
    let output = Command::new("bash")
        .arg(workspace_root().join("scripts/reproduce.sh"))
        .args(["--frames", "lots"])
        .env("LEARNER", "/nonexistent/learner")
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(text(&output).contains("--frames must be a positive integer"));
    let output = Command::new("bash")
        .arg(workspace_root().join("scripts/reproduce.sh"))
        .args(["--no-stop-rooms", "garage"])
        .env("LEARNER", "/nonexistent/learner")
        .output()
        .unwrap();
    assert_eq!(output.status.code(), Some(2));
    assert!(text(&output).contains("unknown room 'garage'"));
}
