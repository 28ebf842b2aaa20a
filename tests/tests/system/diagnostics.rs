//! Diagnostics (`runtime::diagnostics`, the sim binary's own): `RUST_LOG` turns on the
//! dependencies' and our own tracing output on stderr in every binary; without it a
//! process prints what it always printed, nothing more; a remote actor that cannot
//! connect names the reason Zenoh logged, by default.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

use system_tests::{binaries, reserve_local_port, target_dir};

/// Runs `program` with `args`, `RUST_LOG` set to `filter` or removed, and waits.
fn run(program: &Path, args: &[&str], filter: Option<&str>) -> Output {
    let mut command = Command::new(program);
    command
        .args(args)
        .env_remove("RUST_LOG")
        .env_remove("IOX2_LOG_LEVEL")
        .stdin(Stdio::null());
    if let Some(filter) = filter {
        command.env("RUST_LOG", filter);
    }
    command
        .output()
        .unwrap_or_else(|error| panic!("cannot run {}: {error}", program.display()))
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// Whether `line` is a line of tracing-subscriber's output (`<time>  DEBUG target: ...`).
fn is_diagnostic(line: &str) -> bool {
    ["TRACE", "DEBUG", "INFO", "WARN", "ERROR"]
        .iter()
        .any(|level| line.split_whitespace().nth(1) == Some(*level))
}

/// A remote actor of a learner that is not there: a reserved loopback port nobody
/// listens on, a valid credentials file, a short idle limit (it gives up, exit 3).
fn unreachable_actor(filter: Option<&str>) -> Output {
    let dir = tempfile::Builder::new()
        .prefix("priornav-diagnostics-")
        .tempdir()
        .unwrap();
    let credentials: PathBuf = dir.path().join("remote-credentials");
    remote::Credentials::generate()
        .unwrap()
        .write(&credentials)
        .unwrap();
    let port = reserve_local_port();
    let endpoint = format!("tcp/127.0.0.1:{}", port.port());
    let output = run(
        &binaries().actor,
        &[
            "--connect",
            &endpoint,
            "--run-id",
            "diagnostics-1",
            "--credentials",
            credentials.to_str().unwrap(),
            "--id",
            "1",
            "--max-idle-s",
            "0.3",
        ],
        filter,
    );
    assert_eq!(output.status.code(), Some(3), "{}", stderr(&output));
    output
}

#[test]
fn a_remote_actor_that_cannot_connect_names_zenohs_reason_and_prints_nothing_new() {
    let output = unreachable_actor(None);
    let text = stderr(&output);
    // Zenoh's own error says only "Unable to connect to any of [...]"; the reason is
    // what it logged, which the error now carries.
    assert!(
        text.contains("Zenoh logged") && text.contains("Connection refused"),
        "{text}"
    );
    // Quiet by default: every line is the actor's own, none is tracing's.
    for line in text.lines() {
        assert!(
            line.starts_with("actor 1: "),
            "unexpected line {line:?} in\n{text}"
        );
    }
}

#[test]
fn rust_log_turns_on_the_dependencies_and_our_own_diagnostics_in_every_binary() {
    // The actor: Zenoh's debug lines and our own.
    let text = stderr(&unreachable_actor(Some("debug")));
    let diagnostics: Vec<&str> = text.lines().filter(|line| is_diagnostic(line)).collect();
    assert!(
        diagnostics.iter().any(|line| line.contains(" zenoh")),
        "no Zenoh diagnostics in\n{text}"
    );
    assert!(
        diagnostics
            .iter()
            .any(|line| line.contains("actor::process: connecting")),
        "no diagnostics of the actor's own in\n{text}"
    );
    // A filter on one target shows that target only.
    let text = stderr(&unreachable_actor(Some("actor=debug")));
    assert!(
        text.lines()
            .filter(|line| is_diagnostic(line))
            .all(|line| line.contains(" actor::")),
        "{text}"
    );

    // The learner (any subcommand) and sim: diagnostics with RUST_LOG, none without.
    let sim = target_dir().join("release").join("sim");
    for (program, args) in [
        (&binaries().learner, &["model-info"][..]),
        (&sim, &["synonyms"][..]),
    ] {
        let quiet = run(program, args, None);
        assert!(quiet.status.success(), "{}", stderr(&quiet));
        assert_eq!(stderr(&quiet), "", "{} {args:?} printed", program.display());
        let loud = run(program, args, Some("debug"));
        assert!(loud.status.success(), "{}", stderr(&loud));
        assert!(
            stderr(&loud).lines().any(is_diagnostic),
            "{} {args:?} with RUST_LOG=debug printed no diagnostics:\n{}",
            program.display(),
            stderr(&loud)
        );
        assert_eq!(quiet.stdout, loud.stdout, "stdout changed with RUST_LOG");
    }

    // A filter that does not parse is reported, and the command still works.
    let bad = run(&binaries().learner, &["model-info"], Some("actor=[="));
    assert!(bad.status.success(), "{}", stderr(&bad));
    assert!(
        stderr(&bad).contains("RUST_LOG") && stderr(&bad).contains("not a valid filter"),
        "{}",
        stderr(&bad)
    );
}
