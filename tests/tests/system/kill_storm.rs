//! A kill storm under the supervisor (`learner train`): while a small budget trains,
//! SIGKILLs at evenly spaced points of the budget, of the learner and of a randomly
//! chosen actor in turn (a seeded choice). Asserts that the budget is reached; that every
//! restarted learner resumed from the newest checkpoint written before its kill (so
//! training never goes back by more than one checkpoint interval); that the final
//! weights are finite and are the newest checkpoint, at the final update count the
//! learner printed; and that no process or shared memory of the run is left.
//!
//! A killed actor must be restarted unless the budget is reached during its restart
//! back-off (the other actor trains on; a fast machine gets there), and the storm ends
//! when the budget is reached; a killed learner must always be restarted, since the
//! budget cannot be reached without it.
//!
//! Each kill waits on state (the run's frame count passing the kill's mark, the victim
//! process existing), never on time, so a slow machine only makes it take longer.

use std::path::PathBuf;
use std::time::{Duration, SystemTime};

use learning::checkpoint::Checkpoint;
use system_tests::{TestRun, process_alive, processes_mentioning, wait_until};

/// Kills in the storm.
const KILLS: u64 = 6;
/// The budget: 20 frames per update (2 actors x 2 envs x T = 5).
const BUDGET_FRAMES: u64 = 40_000;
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

/// Whether the learner has written its final line: the budget is reached.
fn budget_reached(run: &TestRun) -> bool {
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

/// A storm's run: `frames` of 2 actors x one message each per update, a checkpoint
/// every `checkpoint_every_s`, every checkpoint kept (so each kill's newest one can
/// be found); its config written.
fn storm_run(name: &str, frames: u64, checkpoint_every_s: f64) -> TestRun {
    let mut run = TestRun::new(name);
    run.config.frames = frames;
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

#[test]
fn a_kill_storm_loses_at_most_one_checkpoint_interval_per_learner_kill_and_the_budget_is_reached() {
    let mut run = storm_run("kill-storm", BUDGET_FRAMES, 0.5);
    let run_dir = run.run_dir_arg();
    let supervisor = run.spawn_supervisor("supervisor");
    let live = {
        run.wait_for_metrics(STEP, |row| row.updates() >= 1)
            .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));
        run.markers().capture_live()
    };

    let mut state = 0x5eed_u64;
    let mut learner_kills = 0;
    for kill in 0..KILLS {
        let mark = BUDGET_FRAMES * (kill + 1) / (KILLS + 2);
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
        let mut victim = None;
        assert!(
            wait_until(STEP, || {
                victim = run.child_pid(victim_args);
                victim.is_some() || budget_reached(&run)
            }),
            "kill {kill}: no {victim_args:?} process of the run:\n{}",
            run.all_logs()
        );
        let Some(victim) = victim else { break };
        if victim_args == ["serve"] {
            learner_kills += 1;
            kill_learner_and_check_resume(&run, victim, kill);
        } else {
            system_tests::signal(victim, "KILL");
            assert!(
                wait_until(STEP, || !process_alive(victim)),
                "kill {kill}: {victim} survived SIGKILL"
            );
            // The surviving actor keeps training, so on a fast machine the budget can be
            // reached during the restart back-off; then the supervisor rightly stops
            // instead of restarting, and the storm is over.
            let restarted = || run.child_pid(victim_args).is_some_and(|pid| pid != victim);
            assert!(
                wait_until(STEP, || restarted() || budget_reached(&run)),
                "kill {kill}: {victim_args:?} was not restarted:\n{}",
                run.all_logs()
            );
            if !restarted() {
                break;
            }
        }
    }

    // Kills 0 and 2 are of the learner, and the budget cannot be reached while it is
    // down, so at least these two happen on any machine.
    assert!(learner_kills >= 2, "only {learner_kills} learner kill(s)");
    let status = run
        .wait_exit(supervisor, STEP * 2)
        .unwrap_or_else(|| panic!("the budget was not reached:\n{}", run.all_logs()));
    assert!(status.success(), "{}", run.all_logs());
    let log = learner_log(&run);
    let final_line = log
        .lines()
        .rfind(|line| line.starts_with("final: updates"))
        .unwrap_or_else(|| panic!("no final line:\n{log}"));
    let final_updates: u64 = final_line
        .split_whitespace()
        .nth(2)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{final_line}"));
    let (newest_updates, newest_path) = run.checkpoints().pop().expect("a checkpoint");
    assert_eq!(newest_updates, final_updates, "{final_line}");
    let layout_hash = runtime::setup::model_for_run(&run.config)
        .expect("model")
        .layout()
        .layout_hash();
    let checkpoint = Checkpoint::read(&newest_path, layout_hash)
        .unwrap_or_else(|e| panic!("{}: {e}", newest_path.display()));
    assert!(
        checkpoint.counters.frames >= BUDGET_FRAMES,
        "{:?}",
        checkpoint.counters
    );
    assert!(checkpoint.params.iter().all(|v| v.is_finite()));
    assert!(
        resumes(&run).len() >= learner_kills,
        "{learner_kills} learner kills, {} resumes",
        resumes(&run).len()
    );

    assert!(
        wait_until(STEP, || processes_mentioning(&[&run_dir]).is_empty()),
        "left running: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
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
/// Its budget: large enough that eight short lives (each ends at its first new
/// checkpoint) do not use it up, small enough to finish soon after the storm.
const PROGRESS_BUDGET_FRAMES: u64 = 100_000;

/// The learner is SIGKILLed every time it has made progress again (a checkpoint newer
/// than the one it resumed from), 8 times in a row, each life a second or two: a kill
/// after progress is an incident, not a failed start, so the supervisor restarts it
/// every time (before progress-based detection it gave up after 5 such kills, each
/// within 5 s of a start); every restart resumes from the newest checkpoint written
/// before its kill, and the budget is reached.
#[test]
fn a_learner_killed_whenever_it_has_made_progress_again_is_restarted_every_time() {
    let mut run = storm_run("progress-storm", PROGRESS_BUDGET_FRAMES, 0.2);
    let run_dir = run.run_dir_arg();
    let supervisor = run.spawn_supervisor("supervisor");

    // The checkpoint the current learner started from (0: it started fresh).
    let mut resumed_from = 0;
    for kill in 0..PROGRESS_KILLS {
        let mut learner = None;
        assert!(
            wait_until(STEP, || {
                learner = run.child_pid(&["serve"]);
                learner.is_some()
                    && run
                        .checkpoints()
                        .last()
                        .is_some_and(|(updates, _)| *updates > resumed_from)
            }),
            "kill {kill}: no progress since update {resumed_from}:\n{}",
            run.all_logs()
        );
        assert!(
            !budget_reached(&run),
            "kill {kill}: the budget ran out before the storm ended (raise PROGRESS_BUDGET_FRAMES)"
        );
        let learner = learner.expect("waited for it");
        resumed_from = kill_learner_and_check_resume(&run, learner, kill);
    }

    let status = run
        .wait_exit(supervisor, STEP * 2)
        .unwrap_or_else(|| panic!("the budget was not reached:\n{}", run.all_logs()));
    assert!(status.success(), "{}", run.all_logs());
    assert!(budget_reached(&run), "{}", run.all_logs());
    assert!(resumes(&run).len() >= PROGRESS_KILLS);
    assert!(
        wait_until(STEP, || processes_mentioning(&[&run_dir]).is_empty()),
        "left running: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
    );
}
