//! Tests of the supervisor's pure pieces: the restart backoff schedule, run ids and
//! the shared-memory check.

use learner::train::supervisor::{
    BACKOFF_INITIAL, BACKOFF_MAX, BACKOFF_RESET_AFTER, RestartBackoff, make_run_id,
};
use runtime::transport::ServiceNames;
use runtime::transport::shared_memory::{shared_memory_bytes, shared_memory_shortfall};
use std::path::Path;
use std::time::Duration;

fn ms(millis: u64) -> Duration {
    Duration::from_millis(millis)
}

#[test]
fn backoff_doubles_from_a_quarter_second_to_eight() {
    let mut backoff = RestartBackoff::default();
    let delays: Vec<Duration> = (0..7).map(|_| backoff.delay_after(ms(100))).collect();
    assert_eq!(
        delays,
        [
            ms(250),
            ms(500),
            ms(1000),
            ms(2000),
            ms(4000),
            ms(8000),
            ms(8000)
        ]
    );
    assert_eq!(backoff.quick_crashes(), 7);
    assert_eq!((BACKOFF_INITIAL, BACKOFF_MAX), (ms(250), ms(8000)));
    assert_eq!(BACKOFF_RESET_AFTER, ms(5000));
}

#[test]
fn backoff_resets_after_five_seconds_of_life() {
    let mut backoff = RestartBackoff::default();
    for _ in 0..4 {
        backoff.delay_after(ms(10));
    }
    assert_eq!(backoff.delay_after(BACKOFF_RESET_AFTER - ms(1)), ms(4000));
    assert_eq!(
        backoff.delay_after(BACKOFF_RESET_AFTER),
        ms(250),
        "a long life resets it"
    );
    assert_eq!(backoff.quick_crashes(), 1);
    assert_eq!(backoff.delay_after(ms(10)), ms(500));
}

#[test]
fn a_kill_after_progress_restarts_at_once_and_is_never_counted_however_soon() {
    let mut backoff = RestartBackoff::default();
    // Three failed starts in a row: the delay has doubled.
    for _ in 0..3 {
        backoff.delay_after(ms(10));
    }
    assert_eq!(backoff.quick_crashes(), 3);
    // Killed after doing its job, 10 ms into its life: the first delay, count reset,
    // as often as it happens.
    for _ in 0..20 {
        assert_eq!(backoff.delay_after_incident(), BACKOFF_INITIAL);
        assert_eq!(backoff.quick_crashes(), 0);
    }
    // A failed start after an incident starts the doubling again.
    assert_eq!(backoff.delay_after(ms(10)), ms(500));
    assert_eq!(backoff.quick_crashes(), 1);
}

#[test]
fn a_progress_marker_names_the_process_that_wrote_it() {
    let dir = tempfile::Builder::new()
        .prefix("priornav-progress-")
        .tempdir()
        .unwrap();
    let run_dir = runtime::run_dir::RunDir::new(dir.path().join("run"));
    let marker = run_dir.progress_path("actor-3");
    assert!(!runtime::run_dir::made_progress(
        &marker,
        std::process::id()
    ));
    runtime::run_dir::mark_progress(&marker).unwrap();
    assert!(runtime::run_dir::made_progress(&marker, std::process::id()));
    // Another process (a restarted child has another pid) is not vouched for.
    assert!(!runtime::run_dir::made_progress(
        &marker,
        std::process::id() + 1
    ));
    std::fs::write(&marker, "not a pid").unwrap();
    assert!(!runtime::run_dir::made_progress(
        &marker,
        std::process::id()
    ));
}

#[test]
fn run_ids_are_valid_service_names_and_unique_per_start() {
    let check = |dir: &str, expected_prefix: &str| {
        let id = make_run_id(Path::new(dir), 0x1234, 0x18f_0000_0000);
        assert!(id.starts_with(expected_prefix), "{id}");
        assert!(id.ends_with("-1234-18f00000000"), "{id}");
        assert!(
            ServiceNames::for_run(&id).is_ok(),
            "{id} must be a valid run id"
        );
    };
    check("runs/kitchen-gcn-s1", "kitchen-gcn-s1-");
    check("runs/my run (2)", "my_run__2_-");
    check("/", "run-");
    check(&"x".repeat(200), "xxxx");
    assert_ne!(
        make_run_id(Path::new("a"), 1, 2),
        make_run_id(Path::new("a"), 1, 3)
    );
}

#[test]
fn a_run_that_does_not_fit_in_shared_memory_is_refused_with_the_size_it_needs() {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        train: learner::train::flags::TrainArgs,
    }
    // `learner train` with every default (nothing is written: resolving reads nothing).
    let cfg = <Cli as clap::Parser>::parse_from(["learner"])
        .train
        .resolve()
        .unwrap();
    let need = shared_memory_bytes(&cfg).unwrap();
    // The default run: 2 actors, GCN compact, 16 envs x T = 20 in the kitchen; measured
    // in /dev/shm while such a run trained: 2 x 19.9 MB of trajectory segments and
    // 23.1 MB of weights (62.9 MB), before the detector readings grew from 30 to 120
    // floats per observation (+1.5 MB per actor).
    assert_eq!(need.actors, 2);
    assert!(
        (20_500_000..22_500_000).contains(&need.per_actor),
        "{need:?}"
    );
    assert!((22_000_000..24_000_000).contains(&need.weights), "{need:?}");
    assert!(shared_memory_shortfall(&need, need.total()).is_none());
    let problem = shared_memory_shortfall(&need, 64 * 1024 * 1024 - need.total() / 2)
        .expect("a 64 MiB /dev/shm half full is too small");
    assert!(problem.contains("needs 63 MiB"), "{problem}");
    assert!(problem.contains("2 actor(s) x 20.5 MiB"), "{problem}");
    assert!(problem.contains("--shm-size"), "{problem}");
}
