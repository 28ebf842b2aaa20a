//! The harness of the multi-process system tests: it builds the real `learner` and
//! `actor` binaries once per test process, gives every test its own run directory and
//! iceoryx2 run id, spawns the processes with their output in log files, and kills
//! whatever is still running when the test ends, pass or fail.
//!
//! Tests run in parallel (one test process, many threads, plus other engineers' test
//! processes on the same machine), so nothing here is global: each [`TestRun`] has a
//! unique directory (`<tmp>/priornav-systest-<test>-<pid>-<n>-<random>`, a
//! [`tempfile::TempDir`]), a unique `runtime.run_id`, which namespaces its
//! shared-memory services, and, if it listens, a loopback port reserved for it
//! ([`ReservedPort`]).
//!
//! This is test support: its functions panic with a message naming what went wrong
//! (a panic is how a test fails), they never return half-set-up state.
//!
//! # Layout
//! - [`binaries`]: `cargo test --workspace --release --no-run`, once, and the paths.
//! - [`TestRun`]: run directory, `config.json`, child processes, logs, cleanup in `Drop`.
//! - [`wait_until`]: poll a condition every 50 ms with a timeout.
//! - [`MetricsRow`], [`TestRun::metrics`]: `metrics.csv` by column name.
//! - [`shm_entries`], [`RunMarkers`]: the run's iceoryx2 resources in `/dev/shm`.
//! - [`signal`], [`processes_mentioning`]: signals by pid, finding grandchildren.
//! - [`ReservedPort`]: a loopback port no other test (of any test process) can take.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::prelude::ServiceName;
use iceoryx2::service::Service as _;
use iceoryx2::service::messaging_pattern::MessagingPattern;
use learning::loss::ReturnMode;
use learning::model::ModelKind;
use runtime::run_config::{Preset, RunConfig, RuntimeConfig};
use runtime::transport::shared_memory;
pub use runtime::transport::shared_memory::shm_entries;
use runtime::transport::{Ipc, ServiceNames};
use sim::RoomType;
use sim::graph::GraphVariant;

/// How often [`wait_until`] re-checks its condition: fast next to a process start
/// (hundreds of ms), slow enough not to steal a core from the processes under test.
pub const POLL: Duration = Duration::from_millis(50);

/// Paths of the release binaries under test.
#[derive(Debug)]
pub struct Binaries {
    /// `target/release/learner`
    pub learner: PathBuf,
    /// `target/release/actor`
    pub actor: PathBuf,
}

/// The cargo target directory: `CARGO_TARGET_DIR` if set, else `<workspace>/target`.
pub fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(dir) => {
            let dir = PathBuf::from(dir);
            if dir.is_absolute() {
                dir
            } else {
                workspace_root().join(dir)
            }
        }
        None => workspace_root().join("target"),
    }
}

/// The workspace root (this crate lives in `<root>/tests`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")))
}

/// Whether `name` is one of the variables cargo sets for a test process about its
/// package (`CARGO_MANIFEST_DIR`, `CARGO_PKG_*`, `CARGO_CRATE_NAME`, ...), as opposed to
/// the user's configuration (`CARGO_HOME`, `CARGO_TARGET_DIR`, `CARGO_PROFILE_*`, ...),
/// which the inner build must see as the outer one did.
pub fn is_test_process_variable(name: &str) -> bool {
    const SET_FOR_TESTS: [&str; 7] = [
        "CARGO_MANIFEST_DIR",
        "CARGO_MANIFEST_PATH",
        "CARGO_CRATE_NAME",
        "CARGO_BIN_NAME",
        "CARGO_PRIMARY_PACKAGE",
        "CARGO_TARGET_TMPDIR",
        "CARGO_RUSTC_CURRENT_DIR",
    ];
    SET_FOR_TESTS.contains(&name)
        || name.starts_with("CARGO_PKG_")
        || name.starts_with("CARGO_BIN_EXE_")
}

/// The cargo command [`binaries`] runs, `cargo` + [`BUILD_ARGS`] in the workspace root,
/// without the test process's package variables.
pub fn build_command() -> Command {
    let mut cargo = Command::new(env!("CARGO"));
    for (name, _) in std::env::vars_os() {
        if name.to_str().is_some_and(is_test_process_variable) {
            cargo.env_remove(&name);
        }
    }
    cargo.args(BUILD_ARGS).current_dir(workspace_root());
    cargo
}

/// The cargo command [`binaries`] runs (see there for why it is this one).
const BUILD_ARGS: [&str; 4] = ["test", "--workspace", "--release", "--no-run"];

/// Builds `learner` and `actor` in release mode, once per test process, and returns
/// their paths. Panics with cargo's output if the build fails.
///
/// It asks for exactly what the README's test command builds, `cargo test --workspace
/// --release --no-run`, which builds both binaries (their packages have integration
/// tests) with the workspace's test-time feature set. Under `cargo test --workspace
/// --release` that is a no-op (the outer cargo has released its lock while tests run).
/// A plain `cargo build -p learner -p actor` would resolve features without the
/// dev-dependencies (criterion turns on `zerocopy/derive`, under `rand_chacha`), so it
/// rebuilt sim, shared, learner and actor on every clean run: ~3 minutes of the suite.
///
/// The variables cargo sets for the test process describe this package
/// ([`is_test_process_variable`]); they are removed before the inner cargo runs, since
/// a build script that tracks one of them sees it change: ring's tracks
/// `CARGO_MANIFEST_DIR`, so with it set to `tests/` the inner build rebuilt ring and
/// everything above it (rustls, quinn, Zenoh, remote, learner, actor), minutes of every
/// clean run.
pub fn binaries() -> &'static Binaries {
    static BUILT: OnceLock<Result<Binaries, String>> = OnceLock::new();
    let built = BUILT.get_or_init(|| {
        let output = build_command()
            .stdin(Stdio::null())
            .output()
            .map_err(|error| format!("cannot run cargo: {error}"))?;
        if !output.status.success() {
            return Err(format!(
                "cargo {} failed ({}):\n{}",
                BUILD_ARGS.join(" "),
                output.status,
                String::from_utf8_lossy(&output.stderr)
            ));
        }
        let release = target_dir().join("release");
        let binaries = Binaries {
            learner: release.join("learner"),
            actor: release.join("actor"),
        };
        for path in [&binaries.learner, &binaries.actor] {
            if !path.is_file() {
                return Err(format!("cargo built, but {} is missing", path.display()));
            }
        }
        Ok(binaries)
    });
    match built {
        Ok(binaries) => binaries,
        Err(message) => panic!("{message}"),
    }
}

/// Polls `condition` every [`POLL`] until it holds (returns true) or `timeout` passes
/// (returns false).
pub fn wait_until(timeout: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    loop {
        if condition() {
            return true;
        }
        if start.elapsed() >= timeout {
            return false;
        }
        std::thread::sleep(POLL);
    }
}

/// Sends `signal` (`"INT"`, `"TERM"`, `"KILL"`, ...) to `pid` with `kill(1)`. Returns
/// whether `kill` succeeded (false: no such process any more).
pub fn signal(pid: u32, signal: &str) -> bool {
    Command::new("kill")
        .args([format!("-{signal}"), pid.to_string()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|status| status.success())
}

/// Whether a process with this pid exists and is not a zombie.
pub fn process_alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        // Field 3 is the state; the command name before it is in parentheses.
        Ok(stat) => stat
            .rsplit_once(')')
            .and_then(|(_, rest)| rest.split_whitespace().next())
            .is_some_and(|state| state != "Z" && state != "X"),
        Err(_) => false,
    }
}

/// The argument vector of a process (empty if it is gone).
pub fn process_args(pid: u32) -> Vec<String> {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .map(|bytes| {
            bytes
                .split(|&b| b == 0)
                .filter(|arg| !arg.is_empty())
                .map(|arg| String::from_utf8_lossy(arg).into_owned())
                .collect()
        })
        .unwrap_or_default()
}

/// Live processes whose argument vector has an argument equal to every string of
/// `all_of` (e.g. a run directory and `serve`), oldest pid first. This is how a test
/// finds the children a supervisor started: they name the run directory in their
/// arguments, and the directory is unique to one test.
pub fn processes_mentioning(all_of: &[&str]) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    let mut found: Vec<u32> = entries
        .filter_map(|entry| entry.ok()?.file_name().to_str()?.parse::<u32>().ok())
        .filter(|&pid| pid != std::process::id())
        .filter(|&pid| {
            let args = process_args(pid);
            all_of
                .iter()
                .all(|wanted| args.iter().any(|arg| arg == wanted))
        })
        .filter(|&pid| process_alive(pid))
        .collect();
    found.sort_unstable();
    found
}

/// What identifies one run's iceoryx2 resources on disk. iceoryx2 names a service's
/// shared memory after the hash of its name (not the name itself), so the markers are
/// the hashes of `priornav/<run_id>/trajectories` and `.../weights`, computed exactly
/// as iceoryx2 does. Checking for them is precise even while other tests' runs create
/// and remove their own entries in parallel.
#[derive(Clone, Debug)]
pub struct RunMarkers {
    /// Service names of the run.
    pub names: ServiceNames,
    /// iceoryx2 service hashes, as they appear in file names.
    pub hashes: Vec<String>,
}

impl RunMarkers {
    /// The markers of `run_id`'s two publish-subscribe services.
    pub fn for_run(run_id: &str) -> RunMarkers {
        let names = ServiceNames::for_run(run_id).expect("valid run id");
        let hashes = shared_memory::service_hashes(&names);
        RunMarkers { names, hashes }
    }

    /// `/dev/shm` entries of this run's services.
    pub fn shm_entries(&self) -> Vec<String> {
        shm_entries()
            .into_iter()
            .filter(|name| self.hashes.iter().any(|hash| name.contains(hash.as_str())))
            .collect()
    }

    /// Records the numeric ids that name the run's shared memory while it is alive:
    /// each service's unique id (its dynamic config, `iox2_*_<id>.dynamic`) and every
    /// publisher's and subscriber's port id (data segments `iox2_*_<port>.data`,
    /// connections `iox2_*_<sender>_<receiver>.connection`). Opens the services with a
    /// short-lived node of its own and closes them again before returning.
    pub fn capture_live(&self) -> LiveResources {
        use iceoryx2::prelude::{CallbackProgression, PortFactory as _};
        use runtime::transport::{TrajectoryHeader, TransportNode, WeightsHeader};

        let mut ids = BTreeSet::new();
        let config = iceoryx2::config::Config::global_config();
        for name in [&self.names.trajectories, &self.names.weights] {
            let service = ServiceName::new(name).expect("valid service name");
            if let Ok(Some(details)) =
                Ipc::details(&service, config, MessagingPattern::PublishSubscribe)
            {
                ids.insert(details.static_details.unique_service_id().value());
            }
        }
        let node = TransportNode::create("systest-probe").expect("probe node");
        let mut collect_ports =
            |dynamic: &iceoryx2::service::dynamic_config::publish_subscribe::DynamicConfig<_>| {
                dynamic.list_publishers(|publisher| {
                    ids.insert(publisher.publisher_id.value());
                    CallbackProgression::Continue
                });
                dynamic.list_subscribers(|subscriber| {
                    ids.insert(subscriber.subscriber_id.value());
                    CallbackProgression::Continue
                });
            };
        let trajectories = ServiceName::new(&self.names.trajectories).expect("valid name");
        if let Ok(factory) = node
            .node()
            .service_builder(&trajectories)
            .publish_subscribe::<[f32]>()
            .user_header::<TrajectoryHeader>()
            .open()
        {
            collect_ports(factory.dynamic_config());
        }
        let weights = ServiceName::new(&self.names.weights).expect("valid name");
        if let Ok(factory) = node
            .node()
            .service_builder(&weights)
            .publish_subscribe::<[f32]>()
            .user_header::<WeightsHeader>()
            .open()
        {
            collect_ports(factory.dynamic_config());
        }
        LiveResources { ids }
    }

    /// Which of the run's services iceoryx2 still reports as existing (by name).
    pub fn existing_services(&self) -> Vec<String> {
        shared_memory::existing_services(&self.names)
    }
}

/// The numeric ids naming a run's shared memory, captured by
/// [`RunMarkers::capture_live`] while the run was alive.
#[derive(Clone, Debug, Default)]
pub struct LiveResources {
    /// Unique service ids and port ids.
    pub ids: BTreeSet<u128>,
}

impl LiveResources {
    /// `/dev/shm` entries that still carry one of the captured ids: what the run left
    /// behind. A name is `iox2_<config hash>_<id>[_<id>].<kind>`; every `_`-separated
    /// number after the prefix is compared.
    pub fn leftovers(&self) -> Vec<String> {
        shm_entries()
            .into_iter()
            .filter(|name| {
                let stem = name.split('.').next().unwrap_or(name);
                stem.split('_')
                    .skip(2)
                    .filter_map(|token| token.parse::<u128>().ok())
                    .any(|id| self.ids.contains(&id))
            })
            .collect()
    }
}

/// One row of `metrics.csv`, by column name.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MetricsRow {
    /// Column name to value; columns that do not parse as numbers are left out.
    pub values: BTreeMap<String, f64>,
}

impl MetricsRow {
    /// The value of `column`; panics naming the column if the CSV has no such column.
    pub fn get(&self, column: &str) -> f64 {
        match self.values.get(column) {
            Some(&value) => value,
            None => panic!(
                "metrics.csv has no numeric column {column:?} (columns: {:?})",
                self.values.keys().collect::<Vec<_>>()
            ),
        }
    }

    /// `frames` as an integer.
    pub fn frames(&self) -> u64 {
        self.get("frames") as u64
    }

    /// `updates` as an integer.
    pub fn updates(&self) -> u64 {
        self.get("updates") as u64
    }
}

/// Parses `metrics.csv` text: a header line, then one row per line. A torn last line
/// (being written right now) is skipped.
pub fn parse_metrics(text: &str) -> Vec<MetricsRow> {
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let columns: Vec<&str> = header.split(',').map(str::trim).collect();
    lines
        .filter_map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != columns.len() {
                return None;
            }
            let values = columns
                .iter()
                .zip(fields)
                .filter_map(|(column, field)| {
                    field
                        .trim()
                        .parse::<f64>()
                        .ok()
                        .map(|value| (column.to_string(), value))
                })
                .collect();
            Some(MetricsRow { values })
        })
        .collect()
}

/// Where [`ReservedPort`]s are recorded: one lock file per port, shared by every test
/// process on the machine (other checkouts of this workspace included). The gateway
/// tests of `shared/remote` (`gateway.rs`) reserve theirs the same way, in the same
/// directory and range: keep the two in step.
const PORT_LOCKS: &str = "priornav-test-ports";

/// How many ports the reservations draw from.
const PORT_SPAN: u16 = 2000;

/// A loopback port (TCP and UDP) reserved for one test until it drops: a `learner`
/// told to listen on it (`runtime.listen`) binds it, and binds it again after every
/// restart, while no other test can take it in between.
///
/// Why not bind port 0 and pass the port on: a port the OS handed out and that was
/// released again is free for anyone, and the next socket anyone binds to port 0, or
/// any outgoing connection (a Zenoh client's own UDP socket, say), can get it before
/// the learner binds (this failed a QUIC test in CI). And the learner cannot bind port
/// 0 itself and report the port: a restarted learner must listen where the remote
/// actors already connect to, and Zenoh's listening locators are behind its unstable
/// API. So ports are reserved in two ways at once:
/// - they come from a range just below the kernel's ephemeral range
///   (`/proc/sys/net/ipv4/ip_local_port_range`), which the OS never hands out by
///   itself, neither for port 0 nor for outgoing connections;
/// - within it, a test holds an exclusive lock (`flock`) on `<tmp>/priornav-test-ports/
///   <port>.lock` for as long as the reservation lives, so another test of any process
///   skips that port; the kernel releases the lock when the process ends, however it
///   ends, so a killed test never leaves a port reserved. A locked port is also
///   checked to be free (TCP and UDP) of programs that are not tests.
#[derive(Debug)]
pub struct ReservedPort {
    port: u16,
    /// Holds the lock; the reservation ends when it closes.
    _lock: File,
}

impl ReservedPort {
    /// The port number.
    pub fn port(&self) -> u16 {
        self.port
    }
}

/// The kernel's ephemeral port range (`ip_local_port_range`; Linux's default if
/// unreadable).
fn ephemeral_ports() -> (u16, u16) {
    std::fs::read_to_string("/proc/sys/net/ipv4/ip_local_port_range")
        .ok()
        .and_then(|text| {
            let mut bounds = text.split_whitespace().map(|n| n.parse::<u16>().ok());
            Some((bounds.next()??, bounds.next()??))
        })
        .unwrap_or((32768, 60999))
}

/// The ports reservations come from: the [`PORT_SPAN`] ports right below the ephemeral
/// range, or right above it if it starts too low.
fn reservable_ports() -> std::ops::Range<u16> {
    let (low, high) = ephemeral_ports();
    if low >= 1024 + PORT_SPAN {
        low - PORT_SPAN..low
    } else if high <= u16::MAX - PORT_SPAN {
        high + 1..high + 1 + PORT_SPAN
    } else {
        panic!("the ephemeral port range {low}-{high} leaves no ports to reserve for tests")
    }
}

/// Reserves a loopback port for TCP and UDP listeners (see [`ReservedPort`]); panics if
/// every port of the range is taken.
pub fn reserve_local_port() -> ReservedPort {
    let locks = std::env::temp_dir().join(PORT_LOCKS);
    std::fs::create_dir_all(&locks)
        .unwrap_or_else(|error| panic!("cannot create {}: {error}", locks.display()));
    let range = reservable_ports();
    for port in range.clone() {
        let path = locks.join(format!("{port}.lock"));
        // Lock files are never removed: removing one while another process opens it
        // would let two processes lock two different files of the same name.
        let lock = File::options()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .unwrap_or_else(|error| panic!("cannot open {}: {error}", path.display()));
        if lock.try_lock().is_err() {
            continue;
        }
        let free = std::net::TcpListener::bind(("127.0.0.1", port)).is_ok()
            && std::net::UdpSocket::bind(("127.0.0.1", port)).is_ok();
        if free {
            return ReservedPort { port, _lock: lock };
        }
    }
    panic!(
        "every port of {}..{} on 127.0.0.1 is reserved or in use",
        range.start, range.end
    )
}

/// A process this test started.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Proc(usize);

#[derive(Debug)]
struct Spawned {
    label: String,
    child: Child,
    log: PathBuf,
    exit: Option<ExitStatus>,
}

/// The tiny run every test starts from: A3C compact in the kitchen, 2 environments,
/// T = 5 (10 frames per message), one message per update, a checkpoint every second,
/// a practically endless frame budget, progress every half second.
pub fn tiny_config(run_dir: &Path, run_id: &str) -> RunConfig {
    RunConfig {
        room: RoomType::Kitchen,
        model: ModelKind::A3c,
        preset: Preset::Compact,
        sizes: Preset::Compact.sizes(),
        frames: 1_000_000_000,
        envs: 2,
        rollout: 5,
        with_stop: false,
        seed: 7,
        world_seed: sim::generator::DEFAULT_WORLD_SEED,
        world: sim::world::WorldConfig::default(),
        learning_rate: 7e-4,
        start_curriculum_frames: 0,
        return_mode: ReturnMode::VTrace,
        hyperparameters: Default::default(),
        graph: GraphVariant::Mined,
        graph_file: None,
        word_vectors: None,
        scenes: None,
        run_dir: run_dir.to_path_buf(),
        log_every_s: 0.5,
        learner_threads: 1,
        runtime: RuntimeConfig {
            run_id: run_id.to_string(),
            actors: 1,
            messages_per_update: 1,
            checkpoint_every_s: 1.0,
            keep_checkpoints: 5,
            max_actors: 4,
            listen: None,
            actor_gradients: false,
        },
        provenance: None,
    }
}

/// One test's run: a unique directory holding the run directory (`run/`) and the
/// processes' logs (`logs/<label>.log`, stdout and stderr together), the config, and
/// every process the test started.
///
/// Cleanup protocol (`Drop`): every child still running gets SIGKILL and is waited
/// for; then every process still naming this run directory in its arguments (the
/// children a supervisor started) gets SIGKILL; if anything had to be killed, dead
/// iceoryx2 nodes are cleaned; finally the directory is removed (the
/// [`tempfile::TempDir`] drops after `drop` has killed everything). So a failing
/// assertion never leaves processes or files behind.
#[derive(Debug)]
pub struct TestRun {
    /// `<tmp>/priornav-systest-<test>-<pid>-<n>-<random>`
    pub root: PathBuf,
    /// `<root>/run`: the run directory the processes use.
    pub run_dir: PathBuf,
    /// The run's iceoryx2 namespace: `<test>-<pid>-<n>`.
    pub run_id: String,
    /// The configuration written by [`Self::write_config`].
    pub config: RunConfig,
    children: Vec<Spawned>,
    /// Ports reserved by [`Self::reserve_port`]: released when the run drops, after
    /// [`Drop`] has stopped its processes.
    ports: Vec<ReservedPort>,
    /// Removes `root` when the run drops, after [`Drop`] has stopped its processes.
    _root_dir: tempfile::TempDir,
}

static RUN_COUNTER: AtomicU32 = AtomicU32::new(0);

impl TestRun {
    /// A run named after `test` with [`tiny_config`]; `config.json` is not written yet
    /// (change `config` first if needed, then [`Self::write_config`]).
    pub fn new(test: &str) -> TestRun {
        let unique = format!(
            "{test}-{}-{}",
            std::process::id(),
            RUN_COUNTER.fetch_add(1, Ordering::SeqCst)
        );
        let root_dir = tempfile::Builder::new()
            .prefix(&format!("priornav-systest-{unique}-"))
            .tempdir()
            .unwrap_or_else(|error| panic!("cannot create a directory for {unique}: {error}"));
        let root = root_dir.path().to_path_buf();
        let run_dir = root.join("run");
        std::fs::create_dir_all(root.join("logs"))
            .unwrap_or_else(|error| panic!("cannot create {}: {error}", root.display()));
        let config = tiny_config(&run_dir, &unique);
        TestRun {
            root,
            run_dir,
            run_id: unique,
            config,
            children: Vec::new(),
            ports: Vec::new(),
            _root_dir: root_dir,
        }
    }

    /// Writes `run/config.json` from [`Self::config`] (creating `run/`).
    pub fn write_config(&self) {
        std::fs::create_dir_all(&self.run_dir)
            .unwrap_or_else(|error| panic!("cannot create {}: {error}", self.run_dir.display()));
        let text = serde_json::to_string_pretty(&self.config).expect("RunConfig serialises");
        let path = self.run_dir.join("config.json");
        std::fs::write(&path, text)
            .unwrap_or_else(|error| panic!("cannot write {}: {error}", path.display()));
    }

    /// A loopback port (TCP and UDP) reserved for this run until it drops, after its
    /// processes are stopped: no other test can take it while a learner of this run
    /// listens on it, restarts included ([`ReservedPort`]).
    pub fn reserve_port(&mut self) -> u16 {
        let reserved = reserve_local_port();
        let port = reserved.port();
        self.ports.push(reserved);
        port
    }

    /// The run directory as the string passed on command lines.
    pub fn run_dir_arg(&self) -> String {
        self.run_dir.display().to_string()
    }

    /// The one live process of this run whose arguments contain all of `args`
    /// besides the run directory (e.g. `["serve"]`, `["--id", "1"]`): how a test finds
    /// the children a supervisor started.
    pub fn child_pid(&self, args: &[&str]) -> Option<u32> {
        let run_dir = self.run_dir_arg();
        let mut wanted = vec![run_dir.as_str()];
        wanted.extend_from_slice(args);
        match processes_mentioning(&wanted).as_slice() {
            [pid] => Some(*pid),
            _ => None,
        }
    }

    /// Waits up to `timeout` for [`Self::child_pid`]; panics with every log if none.
    pub fn wait_for_child(&self, args: &[&str], timeout: Duration) -> u32 {
        let mut found = None;
        if !wait_until(timeout, || {
            found = self.child_pid(args);
            found.is_some()
        }) {
            panic!("no {args:?} process of the run:\n{}", self.all_logs());
        }
        found.unwrap()
    }

    /// This run's iceoryx2 markers.
    pub fn markers(&self) -> RunMarkers {
        RunMarkers::for_run(&self.run_id)
    }

    /// Spawns `program args` with stdin closed and stdout + stderr in
    /// `logs/<label>.log`.
    pub fn spawn(&mut self, label: &str, program: &Path, args: &[&str]) -> Proc {
        let log = self.root.join("logs").join(format!("{label}.log"));
        let file = File::create(&log)
            .unwrap_or_else(|error| panic!("cannot create {}: {error}", log.display()));
        let stderr = file.try_clone().expect("log file handle clones");
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(file)
            .stderr(stderr)
            .spawn()
            .unwrap_or_else(|error| panic!("cannot start {}: {error}", program.display()));
        self.children.push(Spawned {
            label: label.to_string(),
            child,
            log,
            exit: None,
        });
        Proc(self.children.len() - 1)
    }

    /// `learner train --resume <run> --skip-eval`: the supervisor over the run's own
    /// config.json (written by [`Self::write_config`]).
    pub fn spawn_supervisor(&mut self, label: &str) -> Proc {
        let run_dir = self.run_dir_arg();
        self.spawn(
            label,
            &binaries().learner,
            &["train", "--resume", &run_dir, "--skip-eval"],
        )
    }

    /// `learner serve --run-dir <run>`.
    pub fn spawn_learner_serve(&mut self, label: &str) -> Proc {
        let run_dir = self.run_dir_arg();
        self.spawn(
            label,
            &binaries().learner,
            &["serve", "--run-dir", &run_dir],
        )
    }

    /// `actor --run-dir <run> --id <id> --max-idle-s 30`: the idle limit is short so
    /// that an actor whose learner a test killed for good never outlives the test by
    /// long (the harness kills it anyway).
    pub fn spawn_actor(&mut self, label: &str, id: u32) -> Proc {
        let run_dir = self.run_dir_arg();
        let id = id.to_string();
        self.spawn(
            label,
            &binaries().actor,
            &["--run-dir", &run_dir, "--id", &id, "--max-idle-s", "30"],
        )
    }

    /// The pid of a started process.
    pub fn pid(&self, proc: Proc) -> u32 {
        self.children[proc.0].child.id()
    }

    /// Sends `signal` (`"INT"`, `"TERM"`, `"KILL"`) to a started process.
    pub fn signal(&self, proc: Proc, name: &str) {
        signal(self.pid(proc), name);
    }

    /// The exit status if the process has ended (non-blocking).
    pub fn try_exit(&mut self, proc: Proc) -> Option<ExitStatus> {
        let spawned = &mut self.children[proc.0];
        if spawned.exit.is_none() {
            spawned.exit = spawned.child.try_wait().ok().flatten();
        }
        spawned.exit
    }

    /// Waits up to `timeout` for the process to end; its exit status, or `None` if it
    /// is still running.
    pub fn wait_exit(&mut self, proc: Proc, timeout: Duration) -> Option<ExitStatus> {
        let mut status = None;
        wait_until(timeout, || {
            status = self.try_exit(proc);
            status.is_some()
        });
        status
    }

    /// Waits up to `timeout` for a clean exit (code 0); panics with the process's log
    /// otherwise.
    pub fn expect_clean_exit(&mut self, proc: Proc, timeout: Duration) {
        let status = self.wait_exit(proc, timeout);
        let label = self.children[proc.0].label.clone();
        match status {
            Some(status) if status.code() == Some(0) => {}
            Some(status) => panic!(
                "{label} exited with {status}, expected 0; its log:\n{}",
                self.log(proc)
            ),
            None => panic!(
                "{label} still runs {timeout:?} after it was asked to stop; its log:\n{}",
                self.log(proc)
            ),
        }
    }

    /// SIGINT, then [`Self::expect_clean_exit`] within `timeout`.
    pub fn interrupt_and_expect_clean_exit(&mut self, proc: Proc, timeout: Duration) {
        self.signal(proc, "INT");
        self.expect_clean_exit(proc, timeout);
    }

    /// Everything the process wrote so far (stdout and stderr).
    pub fn log(&self, proc: Proc) -> String {
        let path = &self.children[proc.0].log;
        std::fs::read(path)
            .map(|bytes| String::from_utf8_lossy(&bytes).into_owned())
            .unwrap_or_default()
    }

    /// Logs of every started process, labelled: for failure messages.
    pub fn all_logs(&self) -> String {
        let mut text = String::new();
        for (index, spawned) in self.children.iter().enumerate() {
            let log = self.log(Proc(index));
            // The tail is what explains a failure; whole logs can be long.
            let tail_start = log.len().saturating_sub(4000);
            let tail_start = (tail_start..log.len())
                .find(|&i| log.is_char_boundary(i))
                .unwrap_or(log.len());
            text.push_str(&format!(
                "----- {} (pid {}) -----\n{}\n",
                spawned.label,
                spawned.child.id(),
                &log[tail_start..]
            ));
        }
        text
    }

    /// Waits up to `timeout` for a line of `proc`'s log that contains `needle`;
    /// returns the line.
    pub fn wait_for_line(&self, proc: Proc, needle: &str, timeout: Duration) -> Option<String> {
        let mut found = None;
        wait_until(timeout, || {
            found = self
                .log(proc)
                .lines()
                .find(|line| line.contains(needle))
                .map(str::to_string);
            found.is_some()
        });
        found
    }

    /// Rows of `run/metrics.csv` so far (empty if it does not exist yet).
    pub fn metrics(&self) -> Vec<MetricsRow> {
        std::fs::read_to_string(self.run_dir.join("metrics.csv"))
            .map(|text| parse_metrics(&text))
            .unwrap_or_default()
    }

    /// The last row of `metrics.csv`, if any.
    pub fn last_metrics(&self) -> Option<MetricsRow> {
        self.metrics().pop()
    }

    /// Waits up to `timeout` until the last metrics row satisfies `condition`; returns
    /// that row.
    pub fn wait_for_metrics(
        &self,
        timeout: Duration,
        mut condition: impl FnMut(&MetricsRow) -> bool,
    ) -> Option<MetricsRow> {
        let mut found = None;
        wait_until(timeout, || {
            found = self.last_metrics().filter(|row| condition(row));
            found.is_some()
        });
        found
    }

    /// Checkpoints on disk, oldest first: (updates, path).
    pub fn checkpoints(&self) -> Vec<(u64, PathBuf)> {
        runtime::run_dir::RunDir::new(&self.run_dir)
            .list_checkpoints()
            .unwrap_or_else(|error| {
                panic!(
                    "cannot list checkpoints of {}: {error:#}",
                    self.run_dir.display()
                )
            })
    }

    /// The layout hash of this run's model (what checkpoints and messages carry).
    pub fn layout_hash(&self) -> u64 {
        runtime::setup::model_for_run(&self.config)
            .unwrap_or_else(|error| panic!("cannot build the run's model: {error:#}"))
            .layout()
            .layout_hash()
    }
}

impl Drop for TestRun {
    fn drop(&mut self) {
        let mut killed_any = false;
        for spawned in &mut self.children {
            if spawned.exit.is_none() && matches!(spawned.child.try_wait(), Ok(None)) {
                let _ = signal(spawned.child.id(), "KILL");
                killed_any = true;
            }
            let _ = spawned.child.wait();
        }
        // Grandchildren (a supervisor's learner and actors) name the run directory.
        let run_dir = self.run_dir_arg();
        for pid in processes_mentioning(&[&run_dir]) {
            let _ = signal(pid, "KILL");
            killed_any = true;
        }
        if killed_any {
            // Killed processes leave their iceoryx2 resources behind; free them.
            let _ = runtime::transport::cleanup_dead_nodes(Duration::from_millis(500));
        }
        // `_root_dir` removes the directory as the fields drop, after this.
    }
}
