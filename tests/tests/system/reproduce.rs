//! `scripts/reproduce.sh` end to end on a tiny protocol (bathroom, GCN, one seed, a
//! 3,200-frame budget, 12 evaluation episodes): it trains, selects a checkpoint on
//! validation, evaluates, draws the curves and an episode, writes RESULTS.md; run
//! again it skips the finished run; with the evaluation removed it resumes the run
//! from its checkpoint and evaluates it again; with the run's weights exported,
//! `--from-weights` re-evaluates them and finds its records again.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use system_tests::{binaries, workspace_root};

/// The tiny protocol's plan: the bathroom without Stop, GCN, seed 1, 3,200 frames.
pub(crate) const TINY_PLAN: [&str; 12] = [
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
];

fn reproduce(root: &Path, extra: &[&str]) -> Output {
    let results = root.join("results");
    let results_md = root.join("RESULTS.md");
    let mut args: Vec<String> = TINY_PLAN
        .iter()
        .chain(&[
            "--jobs",
            "1",
            "--trainer",
            "serial",
            "--episodes",
            "3",
            "--picture-tries",
            "4",
        ])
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
    let root = fresh_root("protocol");
    let results = root.path().join("results");
    let run = results.join("runs/bathroom-gcn-s1");

    let first = reproduce(root.path(), &[]);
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
    let results_md = std::fs::read_to_string(root.path().join("RESULTS.md")).unwrap();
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
    let second = reproduce(root.path(), &[]);
    let log = text(&second);
    assert!(second.status.success(), "{log}");
    assert!(
        log.contains("[skip]   bathroom-gcn-s1 (evaluated)"),
        "{log}"
    );

    // A run with a checkpoint but no evaluation resumes and is evaluated again.
    std::fs::remove_file(run.join("eval.json")).unwrap();
    let third = reproduce(root.path(), &[]);
    let log = text(&third);
    assert!(third.status.success(), "{log}");
    assert!(log.contains("[resume] bathroom-gcn-s1"), "{log}");
    assert!(run.join("eval.json").is_file(), "{log}");

    // --from-weights: without weights files it says so; with the run's selected
    // checkpoint exported, it re-evaluates it, finds the committed records again,
    // and regenerates RESULTS.md.
    let none = reproduce(root.path(), &["--from-weights"]);
    assert_eq!(none.status.code(), Some(2), "{}", text(&none));
    assert!(
        text(&none).contains("no weights files in"),
        "{}",
        text(&none)
    );
    let weights = results.join("weights/bathroom-gcn-s1.safetensors");
    let export = Command::new(&binaries().learner)
        .args(["export-weights", "--run-dir"])
        .arg(&run)
        .arg("--out")
        .arg(&weights)
        .output()
        .unwrap();
    assert!(export.status.success(), "{}", text(&export));
    std::fs::remove_file(root.path().join("RESULTS.md")).unwrap();
    let from_weights = reproduce(root.path(), &["--from-weights"]);
    let log = text(&from_weights);
    assert!(from_weights.status.success(), "{log}");
    assert!(log.contains("[same]    bathroom-gcn-s1"), "{log}");
    assert!(
        log.contains("1 of 1 reproduced their committed records exactly, 0 differ, 0 failed"),
        "{log}"
    );
    assert!(root.path().join("RESULTS.md").is_file(), "{log}");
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

/// A stand-in for the learner that records every command line it is given, one per
/// line, and succeeds, so the script's choice of trainer can be read without training.
fn recording_learner(root: &Path) -> (PathBuf, PathBuf) {
    let log = root.join("learner-calls.log");
    let fake = root.join("fake-learner");
    std::fs::write(
        &fake,
        format!("#!/usr/bin/env bash\necho \"$*\" >> '{}'\n", log.display()),
    )
    .unwrap();
    Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
    (fake, log)
}

/// The `train` command lines the script gave the learner (its own flags first).
fn train_calls(calls: &str) -> Vec<String> {
    calls
        .lines()
        .filter(|line| line.starts_with("train "))
        .map(str::to_string)
        .collect()
}

/// A fresh, empty directory for one test, removed when the guard drops (pass or fail).
fn fresh_root(tag: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("priornav-reproduce-{tag}-"))
        .tempdir()
        .unwrap()
}

/// The script on the tiny plan under `root`, `extra` appended, with the recording
/// learner; it must succeed. Returns its output and the learner's calls of this run.
fn reproduce_recorded(
    root: &Path,
    learner: &(PathBuf, PathBuf),
    extra: &[&str],
) -> (String, String) {
    let (fake, log) = learner;
    let _ = std::fs::remove_file(log);
    let output = Command::new("bash")
        .arg(workspace_root().join("scripts/reproduce.sh"))
        .args(TINY_PLAN)
        .args(extra)
        .arg("--results")
        .arg(root.join("results"))
        .arg("--results-md")
        .arg(root.join("RESULTS.md"))
        .env("LEARNER", fake)
        .output()
        .expect("bash runs");
    assert!(output.status.success(), "{}", text(&output));
    (
        text(&output),
        std::fs::read_to_string(log).unwrap_or_default(),
    )
}

#[test]
fn each_trainer_choice_reaches_learner_train_and_a_resumed_run_keeps_its_own() {
    let root = fresh_root("trainer");
    let learner = recording_learner(root.path());
    let results = root.path().join("results");
    let run_with = |trainer: &str| {
        let (out, calls) = reproduce_recorded(root.path(), &learner, &["--trainer", trainer]);
        (out, train_calls(&calls))
    };
    let fresh = "--room bathroom --model gcn --seed 1";

    let (_, calls) = run_with("serial");
    assert_eq!(calls.len(), 1, "{calls:?}");
    assert!(
        calls[0].starts_with(&format!("train --serial {fresh}")),
        "{calls:?}"
    );
    let (_, calls) = run_with("multi");
    assert!(
        calls[0].starts_with(&format!("train --skip-eval {fresh}")),
        "{calls:?}"
    );
    let (_, calls) = run_with("gradients");
    assert!(
        calls[0].starts_with(&format!("train --skip-eval --actor-gradients {fresh}")),
        "{calls:?}"
    );

    // One run left: on two cores or more, auto gives it the actors' gradients.
    let (out, calls) = run_with("auto");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if cores >= 2 {
        assert!(
            out.contains("[trainer] gradients, 1 run(s) at a time"),
            "{out}"
        );
        assert!(calls[0].contains("--actor-gradients"), "{calls:?}");
    } else {
        assert!(
            out.contains("[trainer] serial, 1 run(s) at a time"),
            "{out}"
        );
        assert!(calls[0].starts_with("train --serial"), "{calls:?}");
    }

    // A run interrupted after a checkpoint resumes with the trainer it started with,
    // whatever is asked now: its config says which.
    let run = results.join("runs/bathroom-gcn-s1");
    std::fs::create_dir_all(run.join("checkpoints")).unwrap();
    std::fs::write(run.join("checkpoints/checkpoint-00000001.ckpt"), b"").unwrap();
    let resume = format!("--resume {}", run.display());
    for (config, expected) in [
        (
            r#"{"runtime": {"run_id": "", "actor_gradients": false}}"#,
            "train --serial",
        ),
        (
            r#"{"runtime": {"run_id": "r", "actor_gradients": false}}"#,
            "train --skip-eval",
        ),
        (
            r#"{"runtime": {"run_id": "r", "actor_gradients": true}}"#,
            "train --skip-eval",
        ),
    ] {
        std::fs::write(run.join("config.json"), config).unwrap();
        let (_, calls) = run_with("gradients");
        assert_eq!(calls, [format!("{expected} {resume}")], "{config}");
    }
}

#[test]
fn figures_draw_evaluated_runs_only_and_pictures_need_checkpoints_on_disk() {
    let root = fresh_root("figures");
    let learner = recording_learner(root.path());
    let runs = root.path().join("results/runs");
    // Seed 1 is evaluated and committed (no checkpoints); seed 2 is still training.
    let evaluated = runs.join("bathroom-gcn-s1");
    let training = runs.join("bathroom-gcn-s2");
    for (dir, files) in [
        (&evaluated, &["metrics.csv", "eval.json"][..]),
        (&training, &["metrics.csv"][..]),
    ] {
        std::fs::create_dir_all(dir).unwrap();
        for file in files {
            std::fs::write(dir.join(file), b"").unwrap();
        }
    }
    let report = || reproduce_recorded(root.path(), &learner, &["--report-only"]).1;

    let calls = report();
    let curves = calls
        .lines()
        .find(|line| line.starts_with("plot-curves") && line.contains("curves-no-stop.png"))
        .unwrap_or_else(|| panic!("no curves drawn\n{calls}"));
    assert!(
        curves.contains(&evaluated.display().to_string()),
        "{curves}"
    );
    assert!(
        !curves.contains(&training.display().to_string()),
        "{curves}"
    );
    assert!(!calls.contains("render-episode"), "{calls}");

    // With its checkpoints back on disk, the evaluated run is pictured again.
    std::fs::create_dir_all(evaluated.join("checkpoints")).unwrap();
    std::fs::write(evaluated.join("checkpoints/checkpoint-00000001.ckpt"), b"").unwrap();
    let calls = report();
    assert!(
        calls.contains(&format!("render-episode --run-dir {}", evaluated.display())),
        "{calls}"
    );
}

/// `--plan`'s lines: state, run name, train flags.
fn plan(args: &[&str]) -> Vec<(String, String, String)> {
    let output = Command::new("bash")
        .arg(workspace_root().join("scripts/reproduce.sh"))
        .arg("--plan")
        .args(args)
        .env("LEARNER", &binaries().learner)
        .output()
        .expect("bash runs");
    assert!(output.status.success(), "{}", text(&output));
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(|line| {
            let mut fields = line.splitn(3, '\t').map(str::to_string);
            let mut next = || fields.next().unwrap_or_default();
            (next(), next(), next())
        })
        .collect()
}

#[test]
fn the_plan_lists_the_paper_ablations_by_default_and_any_models_on_request() {
    let root = fresh_root("plan");
    let results = root.path().join("results");
    let results_arg = results.display().to_string();
    let no_runs = [
        "--no-stop-rooms",
        "",
        "--stop-rooms",
        "",
        "--results",
        &results_arg,
    ];

    // The paper's Table 3: GCN, kitchen without Stop, seed 1, random graphs 1-3.
    let default = plan(&no_runs);
    let names: Vec<&str> = default.iter().map(|(_, name, _)| name.as_str()).collect();
    assert_eq!(names.len(), 12, "{names:?}");
    assert_eq!(names[0], "kitchen-gcn-drop-nodes-0.2-s1");
    assert_eq!(names[8], "kitchen-gcn-full-s1");
    assert_eq!(names[11], "kitchen-gcn-random-s3");
    assert_eq!(
        default[11].2,
        "--room kitchen --model gcn --seed 3 --graph random:3"
    );
    assert!(!results.exists(), "--plan wrote {}", results.display());

    // Another model's ablations with Stop, every graph on the seeds asked for.
    let mut args = no_runs.to_vec();
    args.extend([
        "--frames",
        "8000",
        "--ablation-model",
        "tc-gcn-self",
        "--ablation-room",
        "bathroom",
        "--ablation-stop",
        "yes",
        "--ablation-graphs",
        "random,drop-edges:0.4",
        "--ablation-seeds",
        "2,5",
    ]);
    let asked = plan(&args);
    let lines: Vec<(&str, &str)> = asked
        .iter()
        .map(|(_, name, flags)| (name.as_str(), flags.as_str()))
        .collect();
    assert_eq!(
        lines,
        [
            (
                "bathroom-tc-gcn-self-random-stop-s2",
                "--room bathroom --model tc-gcn-self --seed 2 --graph random:2 --stop --start-curriculum-frames 3000"
            ),
            (
                "bathroom-tc-gcn-self-random-stop-s5",
                "--room bathroom --model tc-gcn-self --seed 5 --graph random:5 --stop --start-curriculum-frames 3000"
            ),
            (
                "bathroom-tc-gcn-self-drop-edges-0.4-stop-s2",
                "--room bathroom --model tc-gcn-self --seed 2 --graph drop-edges:0.4 --stop --start-curriculum-frames 3000"
            ),
            (
                "bathroom-tc-gcn-self-drop-edges-0.4-stop-s5",
                "--room bathroom --model tc-gcn-self --seed 5 --graph drop-edges:0.4 --stop --start-curriculum-frames 3000"
            ),
        ]
    );
    assert!(asked.iter().all(|(state, _, _)| state == "todo"));

    // An evaluated run is marked done.
    let done = results.join("runs/bathroom-tc-gcn-self-random-stop-s5");
    std::fs::create_dir_all(&done).unwrap();
    std::fs::write(done.join("eval.json"), "{}").unwrap();
    let states: Vec<String> = plan(&args).into_iter().map(|(state, _, _)| state).collect();
    assert_eq!(states, ["todo", "done", "todo", "todo"]);
}

#[test]
fn the_protocol_script_rejects_a_bad_ablation_option_with_a_message() {
    for (args, message) in [
        (
            ["--ablation-graphs", "drop-edges:1.5"],
            "--ablation-graphs: 'drop-edges:1.5' is not",
        ),
        (
            ["--ablation-stop", "maybe"],
            "--ablation-stop must be yes or no",
        ),
        (["--ablation-room", "garage"], "unknown room 'garage'"),
        (
            ["--ablation-seeds", "one"],
            "seeds must be integers, got 'one'",
        ),
    ] {
        let output = Command::new("bash")
            .arg(workspace_root().join("scripts/reproduce.sh"))
            .args(args)
            .env("LEARNER", "/nonexistent/learner")
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(2), "{}", text(&output));
        assert!(text(&output).contains(message), "{}", text(&output));
    }
}
