//! A kill storm under the supervisor (`learner train`): while a run trains, SIGKILLs,
//! each after the run has trained a fixed number of frames more, of the learner and of
//! a randomly chosen actor in turn (a seeded choice). Asserts that every killed process
//! is restarted; that every restarted learner resumed from the newest checkpoint
//! written before its kill (so training never goes back by more than one checkpoint
//! interval); that training goes on after the storm; and, once the test stops the run
//! (SIGINT to the supervisor), that the final weights are finite and are the newest
//! checkpoint, at the final update count the learner printed and with at least the
//! frames the run had trained, and that no process or shared memory of the run is left.
//!
//! The budget is practically endless ([`system_tests::tiny_config`]): the run ends when
//! the test has done its kills and seen training go on, never by itself, so a fast
//! machine cannot finish the budget before the storm is over (and skip kills), and a
//! slow one only takes longer. Each kill waits on state (the run's frame count passing
//! the kill's mark, a learner's first checkpoint since its start, the victim process
//! existing), never on time.

use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use learning::checkpoint::Checkpoint;
use system_tests::{Proc, TestRun, process_alive, processes_mentioning, wait_until};

/// Kills in the storm.
const KILLS: u64 = 6;
/// Frames per update: 2 actors x one message of 2 envs x T = 5 each.
const FRAMES_PER_UPDATE: u64 = 20;
/// Frames the run trains between two kill marks (measured in `metrics.csv`).
const FRAMES_PER_KILL: u64 = 5_000;
/// Generous bound for any one step of the storm (a restart, the next mark).
const STEP: Duration = Duration::from_secs(90);

fn learner_log(run: &TestRun) -> String {
    std::fs::read_to_string(run.run_dir.join("logs/learner.log")).unwrap_or_default()
}

/// The update counts of every `resumed from ... at update N` line of the learner's log.
fn resumes(run: &TestRun) -> Vec<u64> {
    learner_log(run)
        .lines()
        .filter(|line| line.starts_with("resumed from"))
        .filter_map(|line| line.rsplit(' ').next()?.parse().ok())
        .collect()
}

/// Whether a learner has written its final line (it stopped by itself or was asked to).
fn learner_finished(run: &TestRun) -> bool {
    learner_log(run)
        .lines()
        .any(|line| line.starts_with("final: updates"))
}

/// The newest checkpoint whose file was complete (renamed into place) by `moment`.
fn newest_written_by(run: &TestRun, moment: SystemTime) -> Option<(u64, PathBuf)> {
    run.checkpoints().into_iter().rfind(|(_, path)| {
        std::fs::metadata(path)
            .and_then(|meta| meta.modified())
            .is_ok_and(|written| written <= moment)
    })
}

/// A storm's run: 2 actors x one message each per update, a checkpoint every
/// `checkpoint_every_s`, every checkpoint kept (so each kill's newest one can be
/// found), the harness's practically endless budget; its config written.
fn storm_run(name: &str, checkpoint_every_s: f64) -> TestRun {
    let mut run = TestRun::new(name);
    run.config.runtime.actors = 2;
    run.config.runtime.messages_per_update = 2;
    run.config.runtime.checkpoint_every_s = checkpoint_every_s;
    run.config.runtime.keep_checkpoints = 1000;
    run.write_config();
    run
}

/// SIGKILLs the learner `victim` and waits for its successor's `resumed from` line;
/// asserts that it resumed at least from the newest checkpoint written before the
/// kill (training never goes back further) and returns that update count.
fn kill_learner_and_check_resume(run: &TestRun, victim: u32, kill: impl std::fmt::Display) -> u64 {
    let resumes_before = resumes(run).len();
    let killed_at = SystemTime::now();
    system_tests::signal(victim, "KILL");
    assert!(
        wait_until(STEP, || !process_alive(victim)),
        "kill {kill}: {victim} survived SIGKILL"
    );
    let newest = newest_written_by(run, killed_at).map_or(0, |(updates, _)| updates);
    assert!(
        wait_until(STEP, || resumes(run).len() > resumes_before),
        "kill {kill}: the learner was not restarted:\n{}",
        run.all_logs()
    );
    let resumed_at = resumes(run)[resumes_before];
    assert!(
        resumed_at >= newest,
        "kill {kill}: resumed at update {resumed_at}, but checkpoint {newest} was written before the kill"
    );
    resumed_at
}

/// Waits for a checkpoint newer than update `since` while a learner runs: training goes
/// on (a checkpoint newer than the one the running learner resumed from is its own).
/// Returns that checkpoint's update count and path.
fn wait_for_progress(run: &TestRun, since: u64, what: impl std::fmt::Display) -> (u64, PathBuf) {
    let mut newest = None;
    assert!(
        wait_until(STEP, || {
            newest = run
                .checkpoints()
                .pop()
                .filter(|(updates, _)| *updates > since);
            newest.is_some() && run.child_pid(&["serve"]).is_some()
        }),
        "{what}: no checkpoint newer than update {since}:\n{}",
        run.all_logs()
    );
    newest.expect("waited for it")
}

/// SIGINT to the supervisor (it stops its children, the learner with a final
/// checkpoint) and checks the end state: a clean exit; a final line, printed on the
/// stop; the newest checkpoint is at the final update count, holds finite weights and
/// at least the frames of `progress` (the running learner's own checkpoint, from
/// [`wait_for_progress`]: nothing it had trained is lost); no process of the run is
/// left.
fn stop_and_check(run: &mut TestRun, supervisor: Proc, progress: &(u64, PathBuf)) {
    let layout_hash = run.layout_hash();
    let trained = Checkpoint::read(&progress.1, layout_hash)
        .unwrap_or_else(|e| panic!("{}: {e}", progress.1.display()))
        .counters;
    assert!(
        !learner_finished(run),
        "a learner stopped before it was asked to:\n{}",
        run.all_logs()
    );
    run.interrupt_and_expect_clean_exit(supervisor, STEP * 2);
    let log = learner_log(run);
    let final_line = log
        .lines()
        .rfind(|line| line.starts_with("final: updates"))
        .unwrap_or_else(|| panic!("no final line:\n{log}"));
    assert!(
        log.contains("(stopped by signal)"),
        "the learner did not stop on the supervisor's signal:\n{log}"
    );
    let final_updates: u64 = final_line
        .split_whitespace()
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{final_line}"));
    let (newest_updates, newest_path) = run.checkpoints().pop().expect("a checkpoint");
    assert_eq!(newest_updates, final_updates, "{final_line}");
    let checkpoint = Checkpoint::read(&newest_path, layout_hash)
        .unwrap_or_else(|e| panic!("{}: {e}", newest_path.display()));
    assert!(
        checkpoint.counters.frames >= trained.frames && newest_updates >= trained.updates,
        "the final checkpoint has {:?}, the learner had checkpointed {trained:?}",
        checkpoint.counters
    );
    assert!(checkpoint.params.iter().all(|v| v.is_finite()));
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(STEP, || processes_mentioning(&[&run_dir]).is_empty()),
        "left running: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
    );
}

#[test]
fn a_kill_storm_restarts_every_process_and_loses_at_most_one_checkpoint_interval_per_learner_kill()
{
    let mut run = storm_run("kill-storm", 0.5);
    let supervisor = run.spawn_supervisor("supervisor");
    let live = {
        run.wait_for_metrics(STEP, |row| row.updates() >= 1)
            .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
        run.markers().capture_live()
    };

    let mut state = 0x5eed_u64;
    let mut learner_kills = 0;
    let mut last_resume = 0;
    for kill in 0..KILLS {
        // A learner kill sends the frame count back to its checkpoint's, so the next
        // mark is simply further along: every kill comes after training went on.
        let mark = FRAMES_PER_KILL * (kill + 1);
        run.wait_for_metrics(STEP, |row| row.frames() >= mark)
            .unwrap_or_else(|| {
                panic!(
                    "kill {kill}: {mark} frames not reached:\n{}",
                    run.all_logs()
                )
            });
        state = sim::seeds::splitmix64(state);
        let victim_args: &[&str] = match (kill % 2, state % 2) {
            (0, _) => &["serve"],
            (_, 0) => &["--id", "0"],
            _ => &["--id", "1"],
        };
        if victim_args == ["serve"] {
            // The learner has checkpointed since it started (on a fast machine the
            // mark can come before its first checkpoint interval is over).
            wait_for_progress(&run, last_resume, format_args!("kill {kill}"));
        }
        let victim = run.wait_for_child(victim_args, STEP);
        if victim_args == ["serve"] {
            learner_kills += 1;
            last_resume = kill_learner_and_check_resume(&run, victim, kill);
        } else {
            system_tests::signal(victim, "KILL");
            assert!(
                wait_until(STEP, || !process_alive(victim)),
                "kill {kill}: {victim} survived SIGKILL"
            );
            assert!(
                wait_until(STEP, || run
                    .child_pid(victim_args)
                    .is_some_and(|pid| pid != victim)),
                "kill {kill}: {victim_args:?} was not restarted:\n{}",
                run.all_logs()
            );
        }
    }

    // Training goes on after the storm: the last learner checkpoints past the one it
    // resumed from and another stretch of frames past the last mark.
    let stretch = FRAMES_PER_KILL * (KILLS + 1) / FRAMES_PER_UPDATE;
    let progress = wait_for_progress(&run, last_resume.max(stretch), "after the storm");
    stop_and_check(&mut run, supervisor, &progress);
    assert_eq!(
        resumes(&run).len(),
        learner_kills,
        "one resume per learner kill"
    );
    assert!(
        wait_until(STEP, || live.leftovers().is_empty()
            && run.markers().existing_services().is_empty()),
        "left behind: {:?}, services {:?}",
        live.leftovers(),
        run.markers().existing_services()
    );
}

/// Learner kills in the progress storm.
const PROGRESS_KILLS: usize = 8;

/// The learner is SIGKILLed every time it has made progress again (a checkpoint newer
/// than the one it resumed from), 8 times in a row, each life a second or two: a kill
/// after progress is an incident, not a failed start, so the supervisor restarts it
/// every time (before progress-based detection it gave up after 5 such kills, each
/// within 5 s of a start); every restart resumes from the newest checkpoint written
/// before its kill, and the ninth learner trains on.
#[test]
fn a_learner_killed_whenever_it_has_made_progress_again_is_restarted_every_time() {
    let mut run = storm_run("progress-storm", 0.2);
    let supervisor = run.spawn_supervisor("supervisor");

    // The checkpoint the current learner started from (0: it started fresh).
    let mut resumed_from = 0;
    for kill in 0..PROGRESS_KILLS {
        wait_for_progress(&run, resumed_from, format_args!("kill {kill}"));
        let learner = run.wait_for_child(&["serve"], STEP);
        resumed_from = kill_learner_and_check_resume(&run, learner, kill);
    }
    // The ninth learner trains too.
    let progress = wait_for_progress(&run, resumed_from, "after the storm");
    stop_and_check(&mut run, supervisor, &progress);
    assert_eq!(
        resumes(&run).len(),
        PROGRESS_KILLS,
        "one resume per learner kill"
    );
}
