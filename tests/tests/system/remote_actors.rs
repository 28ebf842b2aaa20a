//! Remote actors over Zenoh on the loopback interface: a remote actor trains beside a
//! local one and survives its own SIGKILL and the learner's; wrong credentials never
//! get in; a rogue publisher with the right credentials has every bad message counted
//! and dropped while training goes on; over QUIC (TLS 1.3), an actor with the run's
//! bundle trains while one with another run's certificates, or none, or speaking plain
//! TCP, is refused.
//!
//! Each test listens on a port of 127.0.0.1 reserved for its run (TCP, or UDP for QUIC;
//! `TestRun::reserve_port`, so no other test can take it, not even while the learner
//! restarts) and names the run directory in every process's arguments (the remote
//! actor through `--credentials <run>/...`), so the harness kills whatever outlives a
//! failing test.

use std::time::Duration;

use remote::session::{TRAJECTORIES_KEY, open_client};
use runtime::transport::{EpisodeSummary, TrajectoryHeader, TrajectoryLayout, encode_index};
use system_tests::{Proc, TestRun, binaries, processes_mentioning, wait_until};
use zenoh::Wait;

/// Upper bound for any one step (start-up, a reconnect, a restart).
const STEP: Duration = Duration::from_secs(90);

/// A supervised run of one local actor that listens on a loopback port reserved for it,
/// over TCP; returns the run, the supervisor and the endpoint.
fn start_listening(name: &str) -> (TestRun, Proc, String) {
    start_listening_on(name, "tcp")
}

/// As [`start_listening`], over `transport` (`tcp` or `quic`).
fn start_listening_on(name: &str, transport: &str) -> (TestRun, Proc, String) {
    let mut run = TestRun::new(name);
    let port = run.reserve_port();
    let endpoint = format!("{transport}/127.0.0.1:{port}");
    run.config.runtime.actors = 1;
    run.config.runtime.messages_per_update = 2;
    run.config.runtime.listen = Some(endpoint.clone());
    run.write_config();
    let supervisor = run.spawn_supervisor("supervisor");
    // The learner writes the bundle last, so once it exists the dictionary and (for
    // quic/) the authority's key exist too.
    let credentials = run.run_dir.join("remote-credentials");
    assert!(
        wait_until(STEP, || credentials.exists()),
        "no credentials file was written:\n{}",
        run.all_logs()
    );
    (run, supervisor, endpoint)
}

/// `actor --connect ... --id <id>` with the run's credentials (or `credentials`).
fn spawn_remote_actor(
    run: &mut TestRun,
    label: &str,
    endpoint: &str,
    id: u32,
    credentials: &std::path::Path,
    max_idle_s: &str,
) -> Proc {
    let id = id.to_string();
    let run_id = run.run_id.clone();
    let credentials = credentials.display().to_string();
    run.spawn(
        label,
        &binaries().actor,
        &[
            "--connect",
            endpoint,
            "--run-id",
            &run_id,
            "--credentials",
            &credentials,
            "--id",
            &id,
            "--max-idle-s",
            max_idle_s,
        ],
    )
}

fn learner_log(run: &TestRun) -> String {
    std::fs::read_to_string(run.run_dir.join("logs/learner.log")).unwrap_or_default()
}

/// The remote message counts of the learner's progress lines in `log`:
/// "... | actors 1 local + 1 remote (57 messages)".
fn remote_messages(log: &str) -> Vec<u64> {
    log.lines()
        .filter_map(|line| number_after(line, " remote ("))
        .collect()
}

/// The whole number right after `marker` in `line` ("sent 12 ..." -> 12).
fn number_after(line: &str, marker: &str) -> Option<u64> {
    line.split(marker).nth(1)?.split(' ').next()?.parse().ok()
}

/// Waits until a progress line written after byte `from` of the learner's log counts
/// more than `more_than` remote messages; returns that count.
fn wait_for_remote_messages(run: &TestRun, from: usize, more_than: u64) -> u64 {
    let mut seen = 0;
    let found = wait_until(STEP, || {
        let log = learner_log(run);
        seen = remote_messages(log.get(from..).unwrap_or(""))
            .last()
            .copied()
            .unwrap_or(0);
        seen > more_than
    });
    assert!(
        found,
        "the learner counted {seen} remote messages, waited for more than {more_than}:\n{}",
        run.all_logs()
    );
    seen
}

fn stop(run: &mut TestRun, supervisor: Proc, remote_actors: &[Proc]) {
    for &actor in remote_actors {
        run.interrupt_and_expect_clean_exit(actor, STEP);
    }
    run.interrupt_and_expect_clean_exit(supervisor, STEP);
    let run_dir = run.run_dir_arg();
    assert!(
        wait_until(STEP, || processes_mentioning(&[&run_dir]).is_empty()),
        "processes outlived the run: {:?}\n{}",
        processes_mentioning(&[&run_dir]),
        run.all_logs()
    );
}

#[test]
fn a_remote_actor_trains_beside_a_local_one_and_comes_back_after_its_kill_and_the_learners() {
    let (mut run, supervisor, endpoint) = start_listening("remote-beside");
    let credentials = run.run_dir.join("remote-credentials");
    let first = spawn_remote_actor(&mut run, "remote-1", &endpoint, 7, &credentials, "60");
    wait_for_remote_messages(&run, 0, 5);
    let line = learner_log(&run)
        .lines()
        .rev()
        .find(|line| line.contains(" remote ("))
        .map(str::to_string)
        .unwrap_or_default();
    assert!(line.contains("actors 1 local + 1 remote"), "{line}");

    // The remote actor is killed and a new one takes its place (what the learner still
    // decodes after the kill may be the first one's messages in flight, so the second
    // one's own count is checked at the end).
    run.signal(first, "KILL");
    run.wait_exit(first, STEP);
    let second = spawn_remote_actor(&mut run, "remote-2", &endpoint, 7, &credentials, "60");
    run.wait_for_line(second, "got weights", STEP)
        .unwrap_or_else(|| {
            panic!(
                "the second remote actor got no weights:\n{}",
                run.all_logs()
            )
        });

    // The learner is killed: the supervisor restarts it from its checkpoint, the remote
    // actor's session reconnects by itself and streams to the new learner, whose count
    // starts again from 0 (the first remote actor's messages died with the old one).
    let resumes = |run: &TestRun| learner_log(run).matches("resumed from").count();
    let resumed_before = resumes(&run);
    let learner = run.wait_for_child(&["serve"], STEP);
    system_tests::signal(learner, "KILL");
    assert!(
        wait_until(STEP, || resumes(&run) > resumed_before),
        "the new learner did not resume:\n{}",
        run.all_logs()
    );
    let mark = learner_log(&run).rfind("resumed from").unwrap_or(0);
    wait_for_remote_messages(&run, mark, 5);
    stop(&mut run, supervisor, &[second]);
    let last = run
        .log(second)
        .lines()
        .rev()
        .find(|line| line.contains("sent "))
        .unwrap_or_default()
        .to_string();
    let sent = number_after(&last, "sent ").unwrap_or(0);
    assert!(
        sent > 0,
        "the second remote actor delivered nothing: {last}"
    );
    let log = learner_log(&run);
    assert!(log.contains("remote: "), "no remote summary:\n{log}");
}

#[test]
fn wrong_credentials_never_get_in_and_a_rogue_publishers_messages_even_finite_poisoned_ones_are_counted_and_dropped()
 {
    let (mut run, supervisor, endpoint) = start_listening("remote-rogue");
    run.wait_for_metrics(STEP, |row| row.updates() >= 2)
        .unwrap_or_else(|| panic!("no updates:\n{}", run.all_logs()));

    // Wrong password: the session is refused at the handshake; the actor retries and
    // gives up after its idle limit (exit 3), having sent nothing.
    let wrong = run.root.join("wrong-credentials");
    std::fs::write(&wrong, "priornav-actor:0123456789abcdef0123456789abcdef\n").unwrap();
    let intruder = spawn_remote_actor(&mut run, "intruder", &endpoint, 9, &wrong, "5");
    let status = run.wait_exit(intruder, STEP);
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(3),
        "the intruder should give up with exit code 3:\n{}",
        run.log(intruder)
    );
    let intruder_log = run.log(intruder);
    assert!(
        intruder_log.contains("cannot open a Zenoh session")
            && !intruder_log.contains("got weights"),
        "{intruder_log}"
    );

    // A rogue publisher with the right credentials: garbage, another run's message,
    // and a message of this run whose shape is not the run's.
    let credentials = remote::Credentials::read(&run.run_dir.join("remote-credentials")).unwrap();
    let session = open_client(&endpoint, &credentials).expect("the right credentials get in");
    let publisher = session.declare_publisher(TRAJECTORIES_KEY).wait().unwrap();
    assert!(
        wait_until(STEP, || publisher
            .matching_status()
            .wait()
            .is_ok_and(|status| status.matching())),
        "the rogue publisher never saw the learner's subscriber"
    );
    let layout = TrajectoryLayout::new(run.config.rollout, run.config.envs, 1, 1).unwrap();
    let mut header = TrajectoryHeader::new(&layout, run.layout_hash(), 99, 3);
    header
        .push_episode(EpisodeSummary {
            success: 0,
            actions: 1,
            shortest: 1,
            target: 0,
            scene_index: 0,
        })
        .unwrap();
    let mut payload = vec![0.0f32; layout.total_len()];
    {
        let regions = layout.split_mut(&mut payload).unwrap();
        regions.targets.fill(encode_index(0));
        regions.actions.fill(encode_index(0));
    }
    let mut other_run = Vec::new();
    remote::wire::encode_trajectory(&mut other_run, "someone-elses-run", &header, &payload);
    let mut poisoned = Vec::new();
    remote::wire::encode_trajectory(&mut poisoned, &run.run_id, &header, &payload);
    // And a message of this run in the run's own shape, every value finite and in
    // range, but one reward of 1e6, which no world gives.
    let dims = *runtime::setup::model_for_run(&run.config)
        .expect("the run's model")
        .dims();
    let run_layout = TrajectoryLayout::new(
        run.config.rollout,
        run.config.envs,
        dims.visual_len,
        dims.detections_len(),
    )
    .unwrap();
    let run_header =
        TrajectoryHeader::new(&run_layout, run.layout_hash(), 100, dims.num_actions as u32);
    let mut run_payload = vec![0.0f32; run_layout.total_len()];
    {
        let regions = run_layout.split_mut(&mut run_payload).unwrap();
        regions.targets.fill(encode_index(0));
        regions.actions.fill(encode_index(0));
        regions.rewards.fill(sim::env::STEP_REWARD);
        regions.rewards[1] = 1e6;
        regions.behaviour_log_probs.fill(-1.0);
    }
    let mut poisoned_reward = Vec::new();
    remote::wire::encode_trajectory(&mut poisoned_reward, &run.run_id, &run_header, &run_payload);
    for bytes in [
        b"not a priornav message".to_vec(),
        other_run,
        poisoned,
        poisoned_reward,
    ] {
        publisher.put(bytes).wait().unwrap();
    }
    let mut line = String::new();
    let counted = wait_until(STEP, || {
        line = learner_log(&run)
            .lines()
            .rev()
            .find(|line| line.contains("| dropped "))
            .unwrap_or_default()
            .to_string();
        // The third one fails validation (layout hash or shape, whichever is checked
        // first), the fourth the task's domain, so at least 4 are dropped in all.
        let total = number_after(&line, "dropped ").unwrap_or(0);
        line.contains("malformed 1")
            && line.contains("wrong-run 1")
            && line.contains("out-of-domain 1")
            && total >= 4
    });
    assert!(
        counted,
        "the rogue messages were not all counted: {line}\n{}",
        run.all_logs()
    );
    // Training went on with the honest actor.
    let before = run.last_metrics().map_or(0, |row| row.updates());
    run.wait_for_metrics(STEP, |row| row.updates() >= before + 5)
        .unwrap_or_else(|| panic!("updates stopped:\n{}", run.all_logs()));
    drop(publisher);
    let _ = session.close().wait();
    stop(&mut run, supervisor, &[]);
}

/// Waits for `label`'s remote actor to give up (exit 3 after its idle limit) without
/// ever getting weights.
fn expect_refused(run: &mut TestRun, actor: Proc, why: &str) {
    let status = run.wait_exit(actor, STEP);
    let log = run.log(actor);
    assert_eq!(
        status.and_then(|s| s.code()),
        Some(3),
        "{why}: the actor should give up with exit code 3:\n{log}"
    );
    assert!(
        log.contains("cannot open a Zenoh session") && !log.contains("got weights"),
        "{why}:\n{log}"
    );
}

#[test]
fn over_quic_the_runs_bundle_trains_and_another_runs_certificates_no_certificate_or_plain_tcp_are_refused()
 {
    let (mut run, supervisor, endpoint) = start_listening_on("remote-quic", "quic");
    let bundle = run.run_dir.join("remote-credentials");
    let credentials = remote::Credentials::read(&bundle).unwrap();
    assert!(
        credentials.tls.is_some(),
        "a quic/ run's bundle carries its certificates"
    );
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        for file in [
            "remote-credentials",
            "remote-dictionary",
            "remote-tls-authority.pem",
        ] {
            let mode = std::fs::metadata(run.run_dir.join(file))
                .unwrap()
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o600, "{file}");
        }
    }
    let honest = spawn_remote_actor(&mut run, "remote-quic", &endpoint, 7, &bundle, "60");
    wait_for_remote_messages(&run, 0, 5);
    assert!(
        learner_log(&run).contains("QUIC (TLS 1.3), certificates checked on both sides"),
        "the progress line names the transport:\n{}",
        learner_log(&run)
    );

    // The right user and password with another run's certificates: the learner's
    // certificate does not chain to that authority and the actor's is not this run's.
    let other = remote::ListenerFiles {
        credentials: run.root.join("other-credentials"),
        dictionary: run.root.join("other-dictionary"),
        tls_authority: run.root.join("other-authority.pem"),
    };
    let (others, _) = other.prepare("quic/127.0.0.1:1", "another-run").unwrap();
    let forged = remote::Credentials {
        tls: others.tls,
        ..credentials.clone()
    };
    let forged_file = run.root.join("forged-credentials");
    forged.write(&forged_file).unwrap();
    let intruder = spawn_remote_actor(&mut run, "other-certs", &endpoint, 8, &forged_file, "5");
    expect_refused(&mut run, intruder, "another run's certificates");

    // Plain TCP to the QUIC port, with the run's own credentials: no session.
    let plain = endpoint.replacen("quic/", "tcp/", 1);
    let intruder = spawn_remote_actor(&mut run, "plain-tcp", &plain, 9, &bundle, "5");
    expect_refused(&mut run, intruder, "plain TCP to a quic/ learner");

    // The user and password alone on quic/: a named error at once, nothing sent.
    let bare = run.root.join("bare-credentials");
    remote::Credentials {
        tls: None,
        ..credentials.clone()
    }
    .write(&bare)
    .unwrap();
    let intruder = spawn_remote_actor(&mut run, "no-certs", &endpoint, 10, &bare, "5");
    let status = run.wait_exit(intruder, STEP);
    let log = run.log(intruder);
    assert!(
        status.is_some_and(|s| !s.success()) && log.contains("no TLS part"),
        "{log}"
    );

    // The honest actor kept training through all of it.
    let sent_before = wait_for_remote_messages(&run, 0, 5);
    wait_for_remote_messages(&run, 0, sent_before);
    stop(&mut run, supervisor, &[honest]);
}
