//! One trainer or evaluator per run directory (`runtime::run_lock`): a second start
//! on a busy run directory is refused with the holder's pid, exit status 75, nothing
//! written; after the holder is SIGKILLed the run resumes; two `reproduce.sh` on one
//! results directory never train the same run twice.

use std::path::Path;
use std::process::Command;
use std::time::Duration;
use system_tests::{TestRun, binaries, wait_until, workspace_root};

/// Generous: a loaded 2-core machine starts a trainer in well under this.
const START: Duration = Duration::from_secs(120);

/// The exit status of a command refused for a busy run directory.
const BUSY: i32 = 75;

/// What the lock file says of its holder, once it has said it.
fn lock_holder(run_dir: &Path) -> String {
    std::fs::read_to_string(run_dir.join("lock")).unwrap_or_default()
}

/// The run directory's entries and each file's size, to see that nothing was written.
fn listing(dir: &Path) -> Vec<(String, u64)> {
    let mut entries: Vec<(String, u64)> = walk(dir)
        .into_iter()
        .map(|path| {
            let size = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
            (path.strip_prefix(dir).unwrap().display().to_string(), size)
        })
        .collect();
    entries.sort();
    entries
}

fn walk(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if path.is_dir() {
            found.extend(walk(&path));
        }
        found.push(path);
    }
    found
}

#[test]
fn a_busy_run_directory_is_refused_naming_its_holder_and_a_sigkilled_holder_leaves_no_lock() {
    let mut run = TestRun::new("run-lock");
    run.write_config();
    let run_dir = run.run_dir_arg();
    let learner = &binaries().learner;
    let first = run.spawn(
        "first",
        learner,
        &["train", "--serial", "--resume", &run_dir],
    );
    let pid = run.pid(first);
    let holds = format!("pid {pid}, learner train --serial");
    assert!(
        // A finished checkpoint, not the temporary file of one being written: a
        // trainer stopped mid-write and then killed would leave nothing to resume.
        wait_until(START, || lock_holder(&run.run_dir).contains(&holds)
            && !run.checkpoints().is_empty()),
        "the serial trainer never held the lock with a checkpoint written:\n{}",
        run.all_logs()
    );
    // Stop it where it is, so "nothing written" compares a still directory.
    run.signal(first, "STOP");
    let before = listing(&run.run_dir);
    let config_before = std::fs::read(run.run_dir.join("config.json")).unwrap();

    for (what, args) in [
        (
            "a supervised trainer",
            vec!["train", "--resume", &run_dir, "--skip-eval"],
        ),
        (
            "a serial trainer",
            vec!["train", "--serial", "--resume", &run_dir],
        ),
        (
            "an evaluation",
            vec!["eval", "--run-dir", &run_dir, "--latest", "--episodes", "1"],
        ),
        (
            "a new run in the directory",
            vec!["train", "--serial", "--run-dir", &run_dir],
        ),
    ] {
        let out = Command::new(learner).args(&args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(BUSY), "{what}: {stderr}");
        assert!(
            stderr.contains(&holds),
            "{what} does not name the holder: {stderr}"
        );
        assert!(
            stderr.contains(&run_dir),
            "{what} does not name the directory: {stderr}"
        );
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        assert_eq!(
            listing(&run.run_dir),
            before,
            "{what} wrote into the run directory"
        );
    }
    assert_eq!(
        std::fs::read(run.run_dir.join("config.json")).unwrap(),
        config_before
    );

    // SIGKILL: no handler runs, and the kernel releases the lock with the process.
    run.signal(first, "KILL");
    assert!(
        run.wait_exit(first, START).is_some(),
        "SIGKILL did not end the trainer"
    );
    let second = run.spawn(
        "second",
        learner,
        &["train", "--serial", "--resume", &run_dir],
    );
    let resumed = run.wait_for_line(second, "resumed from", START);
    assert!(
        resumed.is_some(),
        "the run did not resume:\n{}",
        run.all_logs()
    );
    let holds = format!("pid {}, learner train --serial", run.pid(second));
    assert!(
        wait_until(START, || lock_holder(&run.run_dir).contains(&holds)),
        "the resumed trainer does not hold the lock: {}",
        lock_holder(&run.run_dir)
    );
    // The serial trainer stops at a checkpoint on SIGINT and says how to continue.
    run.signal(second, "INT");
    assert!(
        run.wait_exit(second, START).is_some(),
        "SIGINT did not stop it"
    );
    assert!(
        run.log(second)
            .contains("continue with: learner train --serial --resume"),
        "{}",
        run.log(second)
    );
}

/// A stand-in learner: `train` records its run directory and waits for the test's
/// release file; `eval` writes the run's eval.json (so the run counts as done);
/// anything else (results, plots) succeeds.
fn gated_learner(root: &Path) -> std::path::PathBuf {
    let fake = root.join("gated-learner");
    let script = format!(
        r#"#!/usr/bin/env bash
dir=
prev=
for arg in "$@"; do [[ "$prev" == --run-dir ]] && dir="$arg"; prev="$arg"; done
case "$1" in
    train)
        echo "train $dir" >> '{log}'
        # Bounded: the test releases it long before; a leftover dies on its own.
        for _ in $(seq 1 6000); do [[ -f '{release}' ]] && exit 0; sleep 0.05; done
        exit 1 ;;
    eval) echo '{{}}' > "$dir/eval.json" ;;
esac
exit 0
"#,
        log = root.join("train-calls.log").display(),
        release = root.join("release").display(),
    );
    std::fs::write(&fake, script).unwrap();
    Command::new("chmod").arg("+x").arg(&fake).status().unwrap();
    fake
}

#[test]
fn two_reproduce_scripts_on_one_results_directory_never_train_the_same_run_twice() {
    let mut run = TestRun::new("reproduce-lock");
    let root = run.root.clone();
    let fake = gated_learner(&root);
    let results = root.join("results");
    let script = workspace_root().join("scripts/reproduce.sh");
    let calls = || std::fs::read_to_string(root.join("train-calls.log")).unwrap_or_default();
    let mut start = |label: &str| {
        let mut args: Vec<String> = vec![
            format!("LEARNER={}", fake.display()),
            "bash".into(),
            script.display().to_string(),
        ];
        // reproduce.rs's tiny plan with two seeds (a later flag wins), one run at a time.
        args.extend(super::reproduce::TINY_PLAN.map(String::from));
        args.extend(["--seeds", "1,2", "--jobs", "1", "--trainer", "serial"].map(String::from));
        args.extend([
            "--results".to_string(),
            results.display().to_string(),
            "--results-md".to_string(),
            root.join("RESULTS.md").display().to_string(),
        ]);
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        // env(1) hands the script LEARNER, the gated stand-in.
        run.spawn(label, Path::new("/usr/bin/env"), &args)
    };
    let first = start("first");
    assert!(
        wait_until(START, || calls().lines().count() == 1),
        "the first script never trained:\n{}",
        run.all_logs()
    );
    let second = start("second");
    // The second script finds the first's run busy and takes the other one.
    assert!(
        wait_until(START, || calls().lines().count() == 2),
        "the second script trained nothing:\n{}",
        run.all_logs()
    );
    std::fs::write(root.join("release"), "").unwrap();
    run.expect_clean_exit(first, START);
    run.expect_clean_exit(second, START);
    let mut trained: Vec<String> = calls().lines().map(str::to_string).collect();
    trained.sort();
    let runs = |seed: u32| {
        format!(
            "train {}",
            results.join(format!("runs/bathroom-gcn-s{seed}")).display()
        )
    };
    assert_eq!(trained, [runs(1), runs(2)], "{}", run.all_logs());
    assert!(
        run.log(second).contains("[busy]   bathroom-gcn-s1"),
        "{}",
        run.log(second)
    );
}
