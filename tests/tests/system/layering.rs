//! The crates' layering (ARCHITECTURE.md), checked on their manifests and on their
//! source: each crate depends only on the layers below it, and the processes reach
//! shared memory and the network only through the runtime and remote crates.
//!
//! ```text
//!   sim  <-  runtime  <-  remote  <-  actor, learner
//!   learning  <-  runtime
//! ```
//!
//! `learning` (the math) builds without the simulator, iceoryx2, clap or anyhow;
//! `sim` depends on no other workspace crate; the actor never depends on the learner;
//! the Python binding (`sim/python`) uses `sim` and `learning` only.

use std::collections::BTreeSet;
use std::path::Path;

/// The names of the `[dependencies]` of the crate in `dir` (relative to the workspace).
fn dependencies(dir: &str) -> BTreeSet<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let path = root.join(dir).join("Cargo.toml");
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let manifest: toml::Table = text.parse().unwrap();
    manifest
        .get("dependencies")
        .and_then(|d| d.as_table())
        .map(|d| d.keys().cloned().collect())
        .unwrap_or_default()
}

fn assert_none_of(dir: &str, forbidden: &[&str]) {
    let deps = dependencies(dir);
    assert!(!deps.is_empty(), "{dir} has no [dependencies]: wrong path?");
    for name in forbidden {
        assert!(
            !deps.contains(*name),
            "{dir} must not depend on {name} (ARCHITECTURE.md); it has {deps:?}"
        );
    }
}

#[test]
fn the_math_crate_knows_no_simulator_ipc_or_command_line() {
    assert_none_of(
        "shared/learning",
        &[
            "sim",
            "runtime",
            "actor",
            "learner",
            "iceoryx2",
            "clap",
            "anyhow",
            "signal-hook",
            "zenoh",
            "remote",
        ],
    );
}

#[test]
fn the_simulator_depends_on_no_other_workspace_crate() {
    assert_none_of(
        "sim",
        &[
            "learning", "runtime", "remote", "actor", "learner", "iceoryx2", "zenoh",
        ],
    );
}

#[test]
fn the_python_binding_builds_on_the_simulator_and_the_math_alone() {
    // sim/python: no processes, IPC or network in a Python extension module.
    assert_none_of(
        "sim/python",
        &[
            "runtime", "remote", "actor", "learner", "iceoryx2", "zenoh", "clap", "anyhow",
        ],
    );
}

#[test]
fn the_runtime_and_the_actor_never_depend_on_the_learner() {
    assert_none_of("shared/runtime", &["actor", "learner"]);
    assert_none_of("actor", &["learner"]);
}

#[test]
fn zenoh_stays_behind_the_remote_crate_and_the_remote_crate_below_the_processes() {
    // The shared-memory runtime builds without the network engine.
    assert_none_of("shared/runtime", &["zenoh", "remote"]);
    assert_none_of("shared/remote", &["actor", "learner", "iceoryx2"]);
    assert_none_of("actor", &["zenoh"]);
    assert_none_of("learner", &["zenoh"]);
}

/// Every `.rs` file under `dir` (relative to the workspace), recursively.
fn rust_sources(dir: &str) -> Vec<std::path::PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut pending = vec![root.join(dir)];
    let mut files = Vec::new();
    while let Some(folder) = pending.pop() {
        let entries = std::fs::read_dir(&folder)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", folder.display()));
        for entry in entries {
            let path = entry.unwrap().path();
            if path.is_dir() {
                pending.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                files.push(path);
            }
        }
    }
    files
}

/// The `file:line` places under `dir` whose code (comments removed) names the crate
/// `krate` as a path (`krate::...` or `use krate`).
fn code_naming(dir: &str, krate: &str) -> Vec<String> {
    let path_use = format!("{krate}::");
    let plain_use = format!("use {krate}");
    let mut places = Vec::new();
    for file in rust_sources(dir) {
        let text = std::fs::read_to_string(&file).unwrap();
        for (number, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            if code.contains(&path_use) || code.contains(&plain_use) {
                places.push(format!("{}:{}", file.display(), number + 1));
            }
        }
    }
    places
}

#[test]
fn the_processes_reach_shared_memory_and_the_network_only_through_the_transport_crates() {
    for process in ["actor", "learner"] {
        assert_none_of(process, &["iceoryx2", "zenoh"]);
        for krate in ["iceoryx2", "zenoh"] {
            let places = code_naming(&format!("{process}/src"), krate);
            assert!(
                places.is_empty(),
                "{process} names {krate} in its code (use runtime::transport or remote): {places:?}"
            );
        }
    }
    // The scan itself works: the runtime does name iceoryx2 in its code.
    assert!(!code_naming("shared/runtime/src", "iceoryx2").is_empty());
}
