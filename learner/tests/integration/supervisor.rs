//! Tests of the supervisor's pure pieces: the restart backoff schedule and run ids.

use learner::train::supervisor::{
    BACKOFF_INITIAL, BACKOFF_MAX, BACKOFF_RESET_AFTER, RestartBackoff, make_run_id,
};
use runtime::transport::ServiceNames;
use std::path::Path;
use std::time::Duration;

fn ms(millis: u64) -> Duration {
    Duration::from_millis(millis)
}

#[test]
fn backoff_doubles_from_half_a_second_to_eight() {
    let mut backoff = RestartBackoff::default();
    let delays: Vec<Duration> = (0..7).map(|_| backoff.delay_after(ms(100))).collect();
    assert_eq!(
        delays,
        [
            ms(500),
            ms(1000),
            ms(2000),
            ms(4000),
            ms(8000),
            ms(8000),
            ms(8000)
        ]
    );
    assert_eq!(backoff.quick_crashes(), 7);
    assert_eq!((BACKOFF_INITIAL, BACKOFF_MAX), (ms(500), ms(8000)));
    assert_eq!(BACKOFF_RESET_AFTER, ms(5000));
}

#[test]
fn backoff_resets_after_five_seconds_of_life() {
    let mut backoff = RestartBackoff::default();
    for _ in 0..4 {
        backoff.delay_after(ms(10));
    }
    assert_eq!(backoff.delay_after(BACKOFF_RESET_AFTER - ms(1)), ms(8000));
    assert_eq!(
        backoff.delay_after(BACKOFF_RESET_AFTER),
        ms(500),
        "a long life resets it"
    );
    assert_eq!(backoff.quick_crashes(), 1);
    assert_eq!(backoff.delay_after(ms(10)), ms(1000));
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
