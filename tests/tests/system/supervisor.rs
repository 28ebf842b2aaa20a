//! System tests of the supervisor, `learner train`: it restarts an actor killed with
//! SIGKILL, and a learner killed with SIGKILL, which then resumes from its newest
//! checkpoint while the actors go on streaming to it.
//!
//! The test writes the run's `config.json` itself (tiny A3C run, 2 actors, one message
//! from each per update, a checkpoint every second, its own run id) and starts
//! `learner train --resume <run> --skip-eval`, which keeps that config. The
//! supervisor's children are found by their arguments (they name the run directory,
//! which is unique to the test); the harness kills any that outlive a failing test.

use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use system_tests::{Proc, TestRun, process_alive, processes_mentioning, wait_until};

/// Upper bound for the supervisor to start its children and the first updates.
const STARTUP: Duration = Duration::from_secs(45);
/// Upper bound for the supervisor to stop everything after SIGINT.
const SHUTDOWN: Duration = Duration::from_secs(45);

/// A supervised run of 2 actors.
fn start_supervised(name: &str) -> (TestRun, Proc) {
    let mut run = TestRun::new(name);
    run.config.runtime.actors = 2;
    run.config.runtime.messages_per_update = 2;
    run.write_config();
    let supervisor = run.spawn_supervisor("supervisor");
    (run, supervisor)
}

/// SIGINT to the supervisor: it stops its children and exits 0; none is left.
fn stop_supervised(run: &mut TestRun, supervisor: Proc) {
    run.interrupt_and_expect_clean_exit(supervisor, SHUTDOWN);
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(SHUTDOWN, || processes_mentioning(&[&run_dir]).is_empty()),
        "children outlived the supervisor: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
    );
}

#[test]
fn supervisor_restarts_a_killed_actor_and_updates_continue() {
    let (mut run, supervisor) = start_supervised("supervisor-actor");
    let before = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= 5)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
    let victim = run.wait_for_child(&["--id", "1"], STARTUP);

    system_tests::signal(victim, "KILL");
    let restart_note = run
        .wait_for_line(supervisor, "restarting actor-1", STARTUP)
        .unwrap_or_else(|| panic!("no restart noted:\n{}", run.all_logs()));
    assert!(restart_note.contains("signal 9"), "{restart_note}");
    let mut successor = None;
    assert!(
        wait_until(STARTUP, || {
            successor = run.child_pid(&["--id", "1"]).filter(|&pid| pid != victim);
            successor.is_some()
        }),
        "actor 1 was not restarted:\n{}",
        run.all_logs()
    );
    assert!(!process_alive(victim));

    let after = run
        .wait_for_metrics(STARTUP, |row| row.updates() >= before.updates() + 20)
        .unwrap_or_else(|| panic!("updates stopped after the restart:\n{}", run.all_logs()));
    assert!(after.frames() > before.frames());
    // Two messages of 10 frames per update.
    assert_eq!(after.frames(), after.updates() * 20, "{after:?}");
    stop_supervised(&mut run, supervisor);

    // Where the time went: every process wrote its breakdown, the supervisor printed
    // them; the parts of one add up to its wall time.
    let logs = run.all_logs();
    assert!(logs.contains("where the time went"), "{logs}");
    let breakdown = |process: &str| {
        let path = run.run_dir.join("timing").join(format!("{process}.json"));
        runtime::timing::TimeBreakdown::load(&path).unwrap_or_else(|e| panic!("{e}\n{logs}"))
    };
    let learner = breakdown("learner");
    let sum: f64 = learner.parts.values().sum();
    assert!((sum - learner.wall_s).abs() < 1e-3, "{learner:?}");
    assert!(
        learner.parts.get("backward").is_some_and(|s| *s > 0.0),
        "{learner:?}"
    );
    assert!(learner.frames > 0, "{learner:?}");
    // Actor 0 streamed all along; the restarted actor 1 wrote one for its last life.
    let actor = breakdown("actor-0");
    assert!(
        actor.parts.get("inference").is_some_and(|s| *s > 0.0),
        "{actor:?}"
    );
    assert!(actor.frames > 0, "{actor:?}");
    breakdown("actor-1");
    assert!(logs.contains(&learner.line()[..12]), "{logs}");
}

#[test]
fn supervisor_restarts_a_killed_learner_which_resumes_from_its_checkpoint() {
    let (mut run, supervisor) = start_supervised("supervisor-learner");
    assert!(
        wait_until(STARTUP, || run.checkpoints().len() >= 2),
        "fewer than 2 checkpoints:\n{}",
        run.all_logs()
    );
    let learner = run
        .child_pid(&["serve"])
        .unwrap_or_else(|| panic!("no learner process:\n{}", run.all_logs()));
    let frames_at_kill = run.last_metrics().map_or(0, |row| row.frames());

    let killed_at = SystemTime::now();
    system_tests::signal(learner, "KILL");
    assert!(
        wait_until(SHUTDOWN, || !process_alive(learner)),
        "the learner survived SIGKILL"
    );
    // What the successor must find: the newest checkpoint written before the kill.
    // Checkpoints are renamed into place when complete, so a file's modification time
    // is its write time, and this holds however late this thread reads the directory
    // (the supervisor may already have started the successor).
    let before: Vec<(u64, PathBuf)> = run
        .checkpoints()
        .into_iter()
        .filter(|(_, path)| {
            std::fs::metadata(path)
                .and_then(|meta| meta.modified())
                .is_ok_and(|written| written <= killed_at)
        })
        .collect();
    let (newest_updates, newest_path) = before.last().cloned().expect("checkpoints");

    run.wait_for_line(supervisor, "restarting learner", STARTUP)
        .unwrap_or_else(|| panic!("no restart noted:\n{}", run.all_logs()));
    let resumed = run
        .wait_for_line(supervisor, "resumed from", STARTUP)
        .unwrap_or_else(|| panic!("the new learner did not resume:\n{}", run.all_logs()));
    assert!(
        resumed.ends_with(&format!(
            "resumed from {} at update {newest_updates}",
            newest_path.display()
        )),
        "{resumed}"
    );

    // The actors (not restarted) stream to the new learner: frames keep growing.
    let row = run
        .wait_for_metrics(STARTUP, |row| {
            row.updates() >= newest_updates + 10 && row.frames() > frames_at_kill
        })
        .unwrap_or_else(|| panic!("no updates after the restart:\n{}", run.all_logs()));
    assert_eq!(row.frames(), row.updates() * 20, "{row:?}");
    assert!(
        wait_until(STARTUP, || run
            .checkpoints()
            .iter()
            .any(|checkpoint| !before.contains(checkpoint))),
        "the new learner wrote no checkpoint:\n{}",
        run.all_logs()
    );
    let first_new = run
        .checkpoints()
        .into_iter()
        .filter(|checkpoint| !before.contains(checkpoint))
        .min()
        .expect("a new checkpoint");
    assert!(
        first_new.0 > newest_updates,
        "first new checkpoint {first_new:?} after resuming at {newest_updates}"
    );
    stop_supervised(&mut run, supervisor);
}

#[test]
fn a_learner_whose_supervisor_is_killed_stops_cleanly_with_a_final_checkpoint() {
    let (run, supervisor) = start_supervised("supervisor-killed");
    run.wait_for_metrics(STARTUP, |row| row.updates() >= 5)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
    let learner = run
        .child_pid(&["serve"])
        .unwrap_or_else(|| panic!("learner not found:\n{}", run.all_logs()));
    // The supervisor dies without a word; the kernel tells its children (SIGTERM),
    // and the learner's stdout, a pipe to the dead supervisor, is broken.
    run.signal(supervisor, "KILL");
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(SHUTDOWN, || processes_mentioning(&[&run_dir]).is_empty()),
        "children outlived the killed supervisor: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
    );
    assert!(!process_alive(learner));
    let learner_log = std::fs::read_to_string(run.run_dir.join("logs/learner.log")).unwrap();
    assert!(
        !learner_log.contains("panicked"),
        "the learner panicked instead of stopping:\n{learner_log}"
    );
    // Its final checkpoint holds every update it logged.
    let logged = run.last_metrics().map_or(0, |row| row.updates());
    let newest = run.checkpoints().last().map_or(0, |(updates, _)| *updates);
    assert!(
        newest >= logged,
        "newest checkpoint at update {newest}, metrics logged {logged}:\n{}",
        run.all_logs()
    );

    // `learner train --resume` continues the run from there.
    let mut run = run;
    let resumed = run.spawn_supervisor("supervisor-resumed");
    run.wait_for_line(resumed, &format!("at update {newest}"), STARTUP)
        .unwrap_or_else(|| panic!("not resumed at update {newest}:\n{}", run.all_logs()));
    run.wait_for_metrics(STARTUP, |row| row.updates() >= newest + 5)
        .unwrap_or_else(|| panic!("no updates after resuming:\n{}", run.all_logs()));
    stop_supervised(&mut run, resumed);
}

#[test]
fn a_child_that_fails_at_start_up_again_and_again_stops_the_supervisor_with_its_error() {
    let (mut run, supervisor) = start_supervised("supervisor-gives-up");
    run.wait_for_metrics(STARTUP, |row| row.updates() >= 5)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
    let victim = run.wait_for_child(&["--id", "1"], STARTUP);
    // config.json broken by hand under the running training: a restarted child cannot
    // start any more.
    std::fs::write(run.run_dir.join("config.json"), "{ \"room\": ").unwrap();
    system_tests::signal(victim, "KILL");
    // Restarts after 0.5 + 1 + 2 + 4 s, then it gives up.
    let status = run
        .wait_exit(supervisor, Duration::from_secs(120))
        .unwrap_or_else(|| panic!("the supervisor kept restarting:\n{}", run.all_logs()));
    assert!(!status.success(), "{}", run.all_logs());
    let logs = run.all_logs();
    assert!(logs.contains("actor-1 crashed 5 times in a row"), "{logs}");
    assert!(
        logs.contains("config.json"),
        "the child's error is named:\n{logs}"
    );
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(SHUTDOWN, || processes_mentioning(&[&run_dir]).is_empty()),
        "children outlived the supervisor: {:?}\n{logs}",
        processes_mentioning(&[&run_dir]),
    );
}

#[test]
fn a_run_directory_removed_under_a_running_training_stops_it_with_a_clear_error() {
    let (mut run, supervisor) = start_supervised("supervisor-dir-removed");
    run.wait_for_metrics(STARTUP, |row| row.updates() >= 5)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
    std::fs::remove_dir_all(&run.run_dir).unwrap();
    let status = run
        .wait_exit(supervisor, STARTUP)
        .unwrap_or_else(|| panic!("the supervisor went on:\n{}", run.all_logs()));
    assert!(!status.success());
    let log = run.log(supervisor);
    assert!(
        log.contains("was removed (or lost its config.json) under the running training"),
        "{log}"
    );
    assert!(!log.contains("restarting"), "no crash loop:\n{log}");
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(SHUTDOWN, || processes_mentioning(&[&run_dir]).is_empty()),
        "children outlived the supervisor: {:?}\n{log}",
        processes_mentioning(&[&run_dir]),
    );
}
