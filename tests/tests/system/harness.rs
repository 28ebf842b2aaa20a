//! Tests of the harness itself: metrics parsing, the shared-memory markers, port
//! reservations and run directories (the `system-tests` library has no unit-test
//! binary of its own: one binary fewer to build).

use system_tests::{RunMarkers, TestRun, parse_metrics, reserve_local_port, shm_entries};

/// Whether the lock file of `port`'s reservation is free to lock right now (and
/// leaves it unlocked).
fn reservation_lock_free(port: u16) -> bool {
    let path = std::env::temp_dir()
        .join("priornav-test-ports")
        .join(format!("{port}.lock"));
    let file = std::fs::File::open(&path)
        .unwrap_or_else(|error| panic!("no lock file {}: {error}", path.display()));
    file.try_lock().is_ok()
}

#[test]
fn reserved_ports_are_distinct_locked_and_never_ones_the_os_hands_out() {
    let first = reserve_local_port();
    let second = reserve_local_port();
    assert_ne!(first.port(), second.port());
    let range = std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range").unwrap();
    let bounds: Vec<u16> = range
        .split_whitespace()
        .map(|n| n.parse().unwrap())
        .collect();
    for port in [first.port(), second.port()] {
        assert!(
            port < bounds[0] || port > bounds[1],
            "{port} is in the ephemeral range {bounds:?}"
        );
        // Held: no other test (of this process or another) can reserve it.
        assert!(!reservation_lock_free(port), "{port} is not locked");
        // The learner it is for can listen on it, over TCP and UDP.
        std::net::TcpListener::bind(("127.0.0.1", port)).unwrap();
        std::net::UdpSocket::bind(("127.0.0.1", port)).unwrap();
    }
}

#[test]
fn a_runs_directory_and_its_reservations_go_when_it_drops() {
    let mut run = TestRun::new("harness-drop");
    let port = run.reserve_port();
    run.write_config();
    let root = run.root.clone();
    assert!(run.run_dir.join("config.json").is_file());
    assert!(!reservation_lock_free(port), "{port} is not locked");
    drop(run);
    assert!(!root.exists(), "{} outlived its run", root.display());
}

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

#[test]
fn the_inner_build_drops_the_variables_cargo_sets_for_the_test_process_and_keeps_the_users() {
    for name in [
        "CARGO_MANIFEST_DIR",
        "CARGO_MANIFEST_PATH",
        "CARGO_PKG_NAME",
        "CARGO_PKG_VERSION",
        "CARGO_CRATE_NAME",
        "CARGO_BIN_EXE_learner",
        "CARGO_TARGET_TMPDIR",
        "CARGO_PRIMARY_PACKAGE",
    ] {
        assert!(system_tests::is_test_process_variable(name), "{name}");
    }
    for name in [
        "CARGO",
        "CARGO_HOME",
        "CARGO_TARGET_DIR",
        "CARGO_BUILD_JOBS",
        "CARGO_PROFILE_RELEASE_OPT_LEVEL",
        "RUSTFLAGS",
        "RUSTC_WORKSPACE_WRAPPER",
    ] {
        assert!(!system_tests::is_test_process_variable(name), "{name}");
    }
    // Under `cargo test` this process has CARGO_MANIFEST_DIR (ring's build script
    // tracks it) and the other package variables: the inner build's command removes
    // every one of them and nothing else.
    let command = system_tests::build_command();
    let removed: Vec<String> = command
        .get_envs()
        .filter(|(_, value)| value.is_none())
        .map(|(name, _)| name.to_string_lossy().into_owned())
        .collect();
    let mut expected: Vec<String> = std::env::vars_os()
        .filter_map(|(name, _)| name.into_string().ok())
        .filter(|name| system_tests::is_test_process_variable(name))
        .collect();
    expected.sort();
    let mut removed_sorted = removed.clone();
    removed_sorted.sort();
    assert_eq!(removed_sorted, expected);
    if std::env::var_os("CARGO_MANIFEST_DIR").is_some() {
        assert!(removed.iter().any(|name| name == "CARGO_MANIFEST_DIR"));
    }
}
