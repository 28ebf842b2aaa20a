//! Tests of the harness itself: metrics parsing and the shared-memory markers (the
//! `system-tests` library has no unit-test binary of its own: one binary fewer to build).

use system_tests::{RunMarkers, parse_metrics, shm_entries};

#[test]
fn metrics_are_read_by_column_and_torn_lines_skipped() {
    let rows = parse_metrics("wall_s,frames,updates\n0.5,10,1\n1.0,20,2\n1.5,3");
    assert_eq!(rows.len(), 2);
    assert_eq!(rows[1].frames(), 20);
    assert_eq!(rows[1].updates(), 2);
    assert_eq!(rows[0].get("wall_s"), 0.5);
}

#[test]
fn markers_differ_between_runs_and_services() {
    let a = RunMarkers::for_run("run-a");
    let b = RunMarkers::for_run("run-b");
    assert_eq!(a.hashes.len(), 2);
    assert_ne!(a.hashes[0], a.hashes[1]);
    assert!(a.hashes.iter().all(|hash| !b.hashes.contains(hash)));
}

#[test]
fn markers_name_the_shared_memory_of_a_live_service() {
    use runtime::transport::{TransportConfig, TransportNode, WeightsExpectation, open_services};
    let run_id = format!("harness-markers-{}", std::process::id());
    let markers = RunMarkers::for_run(&run_id);
    assert!(markers.existing_services().is_empty());
    let live = {
        let node = TransportNode::create("harness-markers").unwrap();
        let services = open_services(&node, &markers.names, &TransportConfig::default()).unwrap();
        let expectation = WeightsExpectation {
            layout_hash: 1,
            len: 4,
        };
        let _subscriber = services.weights_subscriber(expectation).unwrap();
        let _publisher = services.weights_publisher(expectation).unwrap();
        assert_eq!(markers.existing_services().len(), 2);
        let live = markers.capture_live();
        // Two services, one publisher, one subscriber.
        assert_eq!(live.ids.len(), 4, "{live:?}");
        let held = live.leftovers();
        assert!(
            held.iter().any(|name| name.ends_with(".dynamic"))
                && held.iter().any(|name| name.ends_with(".data")),
            "a live service's dynamic config and data segment carry its ids: {held:?} of {:?}",
            shm_entries()
        );
        live
    };
    assert!(markers.existing_services().is_empty());
    assert!(live.leftovers().is_empty(), "{:?}", live.leftovers());
}
