//! `learner train` (without `--serial`): the supervisor of a multi-process run. It
//! creates the run directory and its `config.json` (or reuses a run's with `--resume`),
//! starts one `learner serve` and N `actor` processes, restarts whatever dies, stops
//! everything gracefully on SIGINT/SIGTERM, and at the end evaluates the trained run.
//!
//! ```text
//!   learner train ──spawn──> learner serve --run-dir DIR   stdout teed to terminal + logs/learner.log
//!        │        ──spawn──> actor --run-dir DIR --id K    stdout+stderr to logs/actor-K.log
//!        │   every 100 ms: try_wait each child
//!        │     non-zero exit or signal ─> cleanup_dead_nodes, restart after backoff (0.25 s .. 8 s)
//!        │     learner exit 0 (budget reached) ─> SIGTERM actors (5 s, then SIGKILL), evaluate
//!        └── SIGINT/SIGTERM ─> SIGTERM all, wait for the learner's final checkpoint (30 s),
//!                              SIGKILL stragglers, cleanup_dead_nodes, check shared memory
//! ```
//!
//! Shutdown protocol: children run in their own process group, so a terminal's Ctrl-C
//! reaches only the supervisor, which forwards it as SIGTERM in a fixed order of events
//! (no child ever sees a stop it was not told of). On Linux every child also gets
//! SIGTERM from the kernel if the supervisor itself dies (`PR_SET_PDEATHSIG`), so
//! killing the supervisor never leaves a learner training alone.

use crate::eval::{DEFAULT_BATCH, DEFAULT_EPISODES, DEFAULT_EVAL_SEED, EvalArgs, ProtocolArgs};
use crate::train::flags::TrainArgs;
use anyhow::{Context, Result, bail};
use runtime::run_config::RunConfig;
use runtime::run_dir::RunDir;
use runtime::run_lock::{ChildLock, RunLock};
use runtime::transport::shared_memory::{self, Leftovers, shm_entries};
use runtime::transport::{ServiceNames, ShutdownFlag, cleanup_dead_nodes};
use std::collections::BTreeSet;
use std::io::{BufRead, BufReader, Write};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// How often the supervisor looks at its children and its shutdown flag.
const POLL: Duration = Duration::from_millis(100);
/// First restart delay: long enough that a crash loop costs little CPU (it doubles per
/// crash), short enough that a single crash is barely noticed (a learner kill's
/// recovery is this delay, the learner's start and the updates since its last
/// checkpoint: docs/PERFORMANCE.md, kill storms).
pub const BACKOFF_INITIAL: Duration = Duration::from_millis(250);
/// Longest restart delay (the delay doubles per consecutive crash up to this).
pub const BACKOFF_MAX: Duration = Duration::from_secs(8);
/// A child that lived this long before dying starts again from [`BACKOFF_INITIAL`]:
/// its crash is a new incident, not part of a crash loop. Short, so that a kill storm
/// (a kill every few seconds) always restarts after [`BACKOFF_INITIAL`], and long
/// enough that a child failing at start-up (it dies within a second) counts.
pub const BACKOFF_RESET_AFTER: Duration = Duration::from_secs(5);
/// Consecutive failed starts, each within [`BACKOFF_RESET_AFTER`] of its start, after
/// which the supervisor gives up with that child's error (a broken config or binary
/// would otherwise loop forever): with the schedule above about 8 s of retrying. A
/// failed start is a death before the child did its job once (no progress marker,
/// `runtime::run_dir::mark_progress`), or an exit with an error of its own; a child
/// killed by a signal after it made progress is an incident, never counted.
pub const MAX_QUICK_CRASHES: u32 = 5;
/// How long a stopping learner may take for its final checkpoint before SIGKILL.
const LEARNER_STOP_TIMEOUT: Duration = Duration::from_secs(30);
/// How long stopping actors may take before SIGKILL.
const ACTOR_STOP_TIMEOUT: Duration = Duration::from_secs(5);
/// Per-node wait when cleaning the shared memory of dead processes.
const CLEANUP_TIMEOUT: Duration = Duration::from_secs(1);

/// The restart delay schedule of one child: 0.25 s, doubling per consecutive crash up
/// to 8 s; a crash after 5 s of life starts again at 0.25 s.
#[derive(Clone, Debug)]
pub struct RestartBackoff {
    next: Duration,
    quick_crashes: u32,
}

impl Default for RestartBackoff {
    fn default() -> Self {
        RestartBackoff {
            next: BACKOFF_INITIAL,
            quick_crashes: 0,
        }
    }
}

impl RestartBackoff {
    /// The delay before restarting a child that crashed after living `lived`.
    pub fn delay_after(&mut self, lived: Duration) -> Duration {
        if lived >= BACKOFF_RESET_AFTER {
            self.next = BACKOFF_INITIAL;
            self.quick_crashes = 0;
        }
        self.quick_crashes += 1;
        let delay = self.next;
        self.next = (self.next * 2).min(BACKOFF_MAX);
        delay
    }

    /// The delay before restarting a child that was killed after it made progress:
    /// the first one, and the crash count starts again (whatever its age: a kill
    /// storm is not a crash loop).
    pub fn delay_after_incident(&mut self) -> Duration {
        self.quick_crashes = 0;
        self.next = (BACKOFF_INITIAL * 2).min(BACKOFF_MAX);
        BACKOFF_INITIAL
    }

    /// Crashes in a row, each soon after its start.
    pub fn quick_crashes(&self) -> u32 {
        self.quick_crashes
    }
}

/// A run id for `run_dir` made of its directory name, the supervisor's pid and the time
/// in hex, limited to the characters and length [`ServiceNames::for_run`] accepts.
pub fn make_run_id(run_dir: &Path, pid: u32, unix_millis: u128) -> String {
    let base: String = run_dir
        .file_name()
        .map(|name| name.to_string_lossy().into_owned())
        .unwrap_or_default()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect();
    let suffix = format!("{pid:x}-{unix_millis:x}");
    // Room for "-" + suffix within the 64-byte limit.
    let room = runtime::transport::services::MAX_RUN_ID_LEN - suffix.len() - 1;
    let base = if base.is_empty() { "run" } else { &base };
    let base: String = base.chars().take(room).collect();
    format!("{base}-{suffix}")
}

/// `learner train` options beyond the training flags.
#[derive(Clone, Debug, Default)]
pub struct SupervisorOptions {
    /// Actor processes; `None`: the run's config (2 for a new run).
    pub actors: Option<usize>,
    /// Listen for remote actors on this address; `None`: the run's config (none for a
    /// new run).
    pub listen: Option<String>,
    /// The actors send their rollouts' gradients (`runtime.actor_gradients`); a
    /// resumed run keeps its own setting.
    pub actor_gradients: bool,
    /// Continue this run directory with its own config.json.
    pub resume: Option<PathBuf>,
    /// Do not evaluate at the end.
    pub skip_eval: bool,
}

/// How a supervised run ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunOutcome {
    /// The learner reached the frame budget and exited 0.
    Finished,
    /// SIGINT/SIGTERM stopped the run.
    Interrupted,
}

/// What a supervised run reports.
#[derive(Clone, Debug)]
pub struct SupervisorSummary {
    pub outcome: RunOutcome,
    pub run_dir: PathBuf,
    pub wall_s: f64,
    /// Restarts per child name.
    pub restarts: Vec<(String, u32)>,
    /// Shared-memory services of this run still existing after the cleanup (should be none).
    pub leftover_services: Vec<String>,
    /// `/dev/shm` entries carrying this run's service hashes after the cleanup.
    pub leftover_shm: Vec<String>,
}

/// One child process under supervision, restarted on failure.
#[derive(Debug)]
struct Supervised {
    /// `learner` or `actor-K`: log file stem and name in messages.
    name: String,
    program: PathBuf,
    args: Vec<String>,
    log_path: PathBuf,
    /// The learner's stdout is teed to the terminal.
    echo_stdout: bool,
    process: Option<Child>,
    /// The pid of the current (or last) process, to read its progress marker.
    pid: u32,
    /// Where the child records that it has done its job once (`progress/<name>`).
    progress_path: PathBuf,
    tee: Option<JoinHandle<()>>,
    started: Instant,
    restarts: u32,
    backoff: RestartBackoff,
    restart_at: Option<Instant>,
    /// Exited 0 on its own: not restarted.
    finished: bool,
    /// Shares the run directory's lock with the process.
    lock: ChildLock,
}

impl Supervised {
    fn new(
        name: String,
        program: PathBuf,
        args: Vec<String>,
        run_dir: &RunDir,
        echo: bool,
        lock: ChildLock,
    ) -> Self {
        Supervised {
            log_path: run_dir.logs_dir().join(format!("{name}.log")),
            progress_path: run_dir.progress_path(&name),
            pid: 0,
            name,
            program,
            args,
            echo_stdout: echo,
            process: None,
            tee: None,
            started: Instant::now(),
            restarts: 0,
            backoff: RestartBackoff::default(),
            restart_at: None,
            finished: false,
            lock,
        }
    }

    /// Starts the process (appending to its log file).
    fn spawn(&mut self) -> Result<()> {
        let log = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log_path)
            .with_context(|| format!("cannot open {}", self.log_path.display()))?;
        let mut command = Command::new(&self.program);
        command
            .args(&self.args)
            .stdin(Stdio::null())
            .stderr(log.try_clone()?)
            .process_group(0);
        if self.echo_stdout {
            command.stdout(Stdio::piped());
        } else {
            command.stdout(log.try_clone()?);
        }
        let lock = self.lock;
        // SAFETY: prctl and fcntl are async-signal-safe and touch no memory of the
        // parent; nothing here allocates.
        unsafe {
            command.pre_exec(move || {
                #[cfg(target_os = "linux")]
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                lock.keep()
            });
        }
        let mut child = command
            .spawn()
            .with_context(|| format!("cannot start {} ({})", self.name, self.program.display()))?;
        if let Some(stdout) = child.stdout.take() {
            let mut log = log;
            self.tee = Some(std::thread::spawn(move || {
                for line in BufReader::new(stdout).lines() {
                    let Ok(line) = line else { break };
                    // A terminal or pipe that went away must not stop the log.
                    say!("{line}");
                    let _ = writeln!(log, "{line}");
                }
            }));
        }
        self.pid = child.id();
        self.process = Some(child);
        self.started = Instant::now();
        self.restart_at = None;
        Ok(())
    }

    /// Reaps the process if it exited.
    fn try_exit(&mut self) -> Result<Option<ExitStatus>> {
        let Some(child) = self.process.as_mut() else {
            return Ok(None);
        };
        let status = child
            .try_wait()
            .with_context(|| format!("cannot wait for {}", self.name))?;
        if status.is_some() {
            self.process = None;
            if let Some(tee) = self.tee.take() {
                let _ = tee.join();
            }
        }
        Ok(status)
    }

    fn signal(&self, signal: libc::c_int) {
        if let Some(child) = &self.process {
            // SAFETY: kill(2) on our own, not yet reaped child's pid.
            unsafe {
                libc::kill(child.id() as libc::pid_t, signal);
            }
        }
    }
}

/// Describes an exit status the way the restart log line shows it.
fn describe(status: ExitStatus) -> String {
    match (status.code(), status.signal()) {
        (Some(code), _) => format!("exit status {code}"),
        (None, Some(signal)) => format!("killed by signal {signal}"),
        (None, None) => "exit status unknown".to_string(),
    }
}

/// Sends `signal` to every running child in `children`, then waits up to `timeout` for
/// them to exit; SIGKILLs and reaps whoever is left. Returns the names of those killed.
fn stop_children(
    children: &mut [&mut Supervised],
    signal: libc::c_int,
    timeout: Duration,
) -> Vec<String> {
    for child in children.iter() {
        child.signal(signal);
    }
    let deadline = Instant::now() + timeout;
    while Instant::now() < deadline && children.iter().any(|c| c.process.is_some()) {
        for child in children.iter_mut() {
            let _ = child.try_exit();
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let mut killed = Vec::new();
    for child in children.iter_mut() {
        if let Some(mut process) = child.process.take() {
            let _ = process.kill();
            let _ = process.wait();
            if let Some(tee) = child.tee.take() {
                let _ = tee.join();
            }
            killed.push(child.name.clone());
        }
    }
    killed
}

/// The run's config: a new run's (fresh run id, written to `config.json`), or the
/// resumed run's own.
fn prepare_run(args: &TrainArgs, options: &SupervisorOptions) -> Result<(RunConfig, RunLock)> {
    let (mut cfg, lock) =
        crate::train::flags::new_or_resumed(args, options.resume.as_deref(), "learner train")?;
    if cfg.runtime.run_id.is_empty() || options.resume.is_none() {
        let millis = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map(|d| d.as_millis())
            .unwrap_or(0);
        cfg.runtime.run_id = make_run_id(&cfg.run_dir, std::process::id(), millis);
    }
    if let Some(actors) = options.actors {
        cfg.runtime.actors = actors;
        if options.resume.is_none() {
            // One message from each actor per update (one at least: with --actors 0
            // every message comes from remote actors).
            cfg.runtime.messages_per_update = actors.max(1);
        }
    }
    if let Some(endpoint) = &options.listen {
        cfg.runtime.listen = Some(endpoint.clone());
    }
    if options.actor_gradients && options.resume.is_none() {
        cfg.runtime.actor_gradients = true;
    }
    if let Some(endpoint) = &cfg.runtime.listen {
        // Here rather than in the learner: a bad address must stop the run once, not
        // crash every learner start.
        remote::session::check_endpoint(endpoint)?;
    }
    cfg.check().map_err(anyhow::Error::msg)?;
    ServiceNames::for_run(&cfg.runtime.run_id)?;
    if let Some(problem) = shared_memory::shared_memory_problem(&cfg)? {
        bail!("{problem}");
    }
    let run_dir = RunDir::new(&cfg.run_dir);
    run_dir.create_with_config(&cfg)?;
    std::fs::create_dir_all(run_dir.logs_dir())
        .with_context(|| format!("cannot create {}", run_dir.logs_dir().display()))?;
    Ok((cfg, lock))
}

fn note(message: &str) {
    eprintln!("supervisor: {message}");
}

/// `learner train`: runs a supervised multi-process training (see the module doc).
pub fn train_supervised(
    args: &TrainArgs,
    options: &SupervisorOptions,
) -> Result<SupervisorSummary> {
    let shutdown = ShutdownFlag::install()?;

    let learner_exe = std::env::current_exe().context("cannot locate the learner executable")?;
    let actor_exe = learner_exe.with_file_name("actor");
    if !actor_exe.is_file() {
        bail!(
            "actor binary not found at {}: build it with cargo build --release -p actor",
            actor_exe.display()
        );
    }
    // Only now touch the run directory (a missing binary must not leave a half-made run).
    // The lock is held until this function returns (the evaluation included) and by
    // every child while it lives.
    let (cfg, lock) = prepare_run(args, options)?;
    let run_dir = cfg.run_dir.clone();
    let names = ServiceNames::for_run(&cfg.runtime.run_id)?;
    let logs = RunDir::new(&run_dir).logs_dir();
    // Breakdowns of an earlier start of this run would be read as this one's.
    let _ = std::fs::remove_dir_all(RunDir::new(&run_dir).timing_dir());
    // Progress markers of an earlier start would vouch for processes that are gone
    // (a pid can be reused).
    let _ = std::fs::remove_dir_all(RunDir::new(&run_dir).progress_dir());
    let (mut learner, mut actors) = children(&cfg, learner_exe, &actor_exe, &lock);

    // Stale shared memory of killed processes (e.g. a previous supervisor's children).
    let shm_before = shm_entries();
    let cleaned = cleanup_dead_nodes(CLEANUP_TIMEOUT)?;
    if cleaned.cleaned + cleaned.failed > 0 {
        note(&format!(
            "cleaned {} dead node(s) ({} failed)",
            cleaned.cleaned, cleaned.failed
        ));
    }
    note(&format!(
        "run {} in {}: 1 learner + {} actor(s) x {} envs, logs in {}",
        cfg.runtime.run_id,
        run_dir.display(),
        cfg.runtime.actors,
        cfg.envs,
        logs.display()
    ));
    if let Some(endpoint) = &cfg.runtime.listen {
        // The bundle is made here, before any child starts, so it can be copied now.
        let dir = RunDir::new(&run_dir);
        let transport = remote::session::check_endpoint(endpoint)?;
        super::serve::listener_files(&dir).prepare(endpoint, &cfg.runtime.run_id)?;
        // A wildcard listening address is not one to connect to; a TLS certificate
        // names this machine's host name, so that is the one to use.
        let here = remote::tls::machine_host_name().unwrap_or_else(|| "<this host>".into());
        let endpoint = endpoint.replace("0.0.0.0", &here);
        note(&format!(
            "remote actors join with: actor --connect {endpoint} --run-id {} --credentials {} --id K \
             (a copy of that file on their host; K unique, at least {}); {}",
            cfg.runtime.run_id,
            dir.remote_credentials_path().display(),
            cfg.runtime.actors,
            transport.description()
        ));
    }
    let start = Instant::now();
    learner.spawn()?;
    for actor in &mut actors {
        actor.spawn()?;
    }

    let outcome = supervise(&shutdown, &RunDir::new(&run_dir), &mut learner, &mut actors)?;
    stop_after(outcome, &mut learner, &mut actors);
    print_time_breakdowns(&RunDir::new(&run_dir));
    let (leftover_services, leftover_shm) = check_shared_memory(&names, &shm_before)?;

    let restarts = std::iter::once(&learner)
        .chain(actors.iter())
        .map(|c| (c.name.clone(), c.restarts))
        .collect();
    let summary = SupervisorSummary {
        outcome,
        run_dir: run_dir.clone(),
        wall_s: start.elapsed().as_secs_f64(),
        restarts,
        leftover_services,
        leftover_shm,
    };
    note(&format!(
        "{} after {:.1} s",
        match outcome {
            RunOutcome::Finished => "finished",
            RunOutcome::Interrupted => "interrupted",
        },
        summary.wall_s
    ));

    // Evaluation on the paper's protocol.
    match outcome {
        RunOutcome::Finished if !options.skip_eval => evaluate_finished_run(&run_dir)?,
        _ => note(&format!(
            "evaluate with: learner eval --run-dir {}",
            run_dir.display()
        )),
    }
    Ok(summary)
}

/// Prints where each process's time went (the breakdowns the learner and the actors
/// wrote into `timing/`; a restarted process's covers its last life only).
fn print_time_breakdowns(run_dir: &RunDir) {
    let Ok(entries) = std::fs::read_dir(run_dir.timing_dir()) else {
        return;
    };
    let mut paths: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "json"))
        .collect();
    paths.sort();
    note("where the time went (per process, this start):");
    for path in paths {
        match runtime::timing::TimeBreakdown::load(&path) {
            Ok(breakdown) => note(&format!("  {}", breakdown.line())),
            Err(error) => note(&format!("  {error}")),
        }
    }
}

/// The supervised processes of a run: `learner serve` and one actor per
/// `cfg.runtime.actors`, not started yet.
fn children(
    cfg: &RunConfig,
    learner_exe: PathBuf,
    actor_exe: &Path,
    lock: &RunLock,
) -> (Supervised, Vec<Supervised>) {
    let dir_arg = cfg.run_dir.to_string_lossy().into_owned();
    let run_dir = RunDir::new(&cfg.run_dir);
    let lock = lock.for_children();
    let learner = Supervised::new(
        "learner".into(),
        learner_exe,
        vec!["serve".into(), "--run-dir".into(), dir_arg.clone()],
        &run_dir,
        true,
        lock,
    );
    let actors = (0..cfg.runtime.actors)
        .map(|k| {
            Supervised::new(
                format!("actor-{k}"),
                actor_exe.to_path_buf(),
                vec![
                    "--run-dir".into(),
                    dir_arg.clone(),
                    "--id".into(),
                    k.to_string(),
                ],
                &run_dir,
                false,
                lock,
            )
        })
        .collect();
    (learner, actors)
}

/// Watches the children until the learner finishes its budget (`Finished`) or a
/// signal asks to stop (`Interrupted`); restarts any child that dies, with backoff,
/// and gives up (stopping everything) on a child that keeps crashing at start, or
/// on a run directory removed under the running training.
fn supervise(
    shutdown: &ShutdownFlag,
    run_dir: &RunDir,
    learner: &mut Supervised,
    actors: &mut [Supervised],
) -> Result<RunOutcome> {
    loop {
        if shutdown.requested() {
            return Ok(RunOutcome::Interrupted);
        }
        if !run_dir.has_config() {
            stop_everything(learner, actors);
            bail!(
                "the run directory {} was removed (or lost its config.json) under the running \
                 training; the learner and actors are stopped (nothing is left to save to)",
                run_dir.path().display()
            );
        }
        let mut learner_done = false;
        let mut give_up: Option<(String, PathBuf)> = None;
        for child in std::iter::once(&mut *learner).chain(actors.iter_mut()) {
            if let Some(status) = child.try_exit()? {
                if shutdown.requested() {
                    break;
                }
                if status.success() {
                    child.finished = true;
                    if child.name == "learner" {
                        learner_done = true;
                    } else {
                        note(&format!(
                            "{} exited 0 on its own; not restarting it",
                            child.name
                        ));
                    }
                    continue;
                }
                let progressed = runtime::run_dir::made_progress(&child.progress_path, child.pid);
                let delay = if progressed && status.signal().is_some() {
                    child.backoff.delay_after_incident()
                } else {
                    child.backoff.delay_after(child.started.elapsed())
                };
                if child.backoff.quick_crashes() >= MAX_QUICK_CRASHES {
                    give_up = Some((child.name.clone(), child.log_path.clone()));
                    break;
                }
                child.restarts += 1;
                child.restart_at = Some(Instant::now() + delay);
                note(&format!(
                    "restarting {} ({}), restart #{} in {:.1} s",
                    child.name,
                    describe(status),
                    child.restarts,
                    delay.as_secs_f64()
                ));
            }
        }
        if let Some((name, log)) = give_up {
            stop_everything(learner, actors);
            bail!(
                "{name} crashed {MAX_QUICK_CRASHES} times in a row, each within {} s of starting and before it did its job once, or with an error of its own; giving up. Its last words: {} (see {})",
                BACKOFF_RESET_AFTER.as_secs(),
                last_words(&log),
                log.display()
            );
        }
        if shutdown.requested() {
            return Ok(RunOutcome::Interrupted);
        }
        if learner_done {
            return Ok(RunOutcome::Finished);
        }
        for child in std::iter::once(&mut *learner).chain(actors.iter_mut()) {
            if child.restart_at.is_some_and(|at| Instant::now() >= at) {
                let cleaned = cleanup_dead_nodes(CLEANUP_TIMEOUT)?;
                if cleaned.cleaned > 0 {
                    note(&format!("cleaned {} dead node(s)", cleaned.cleaned));
                }
                child.spawn()?;
                tracing::debug!(child = %child.name, pid = child.pid, restarts = child.restarts, "restarted");
            }
        }
        std::thread::sleep(POLL);
    }
}

/// Stops every child (SIGTERM, then SIGKILL after the learner's timeout) and cleans
/// the shared memory of any that died: before the supervisor gives up on a run.
fn stop_everything(learner: &mut Supervised, actors: &mut [Supervised]) {
    let mut all: Vec<&mut Supervised> = std::iter::once(learner).chain(actors.iter_mut()).collect();
    stop_children(&mut all, libc::SIGTERM, LEARNER_STOP_TIMEOUT);
    let _ = cleanup_dead_nodes(CLEANUP_TIMEOUT);
}

/// The last non-empty line of a child's log (its error, when it failed at start-up).
fn last_words(log: &Path) -> String {
    std::fs::read_to_string(log)
        .ok()
        .and_then(|text| {
            text.lines()
                .rev()
                .find(|line| !line.trim().is_empty())
                .map(|line| line.trim().to_string())
        })
        .unwrap_or_else(|| "(its log is empty)".into())
}

/// Stops the children after `outcome`: after a finished budget only the actors are
/// left (the learner has exited with its final checkpoint); after a signal every
/// child gets SIGTERM and the learner time for its final checkpoint. Stragglers are
/// killed.
fn stop_after(outcome: RunOutcome, learner: &mut Supervised, actors: &mut [Supervised]) {
    let mut all: Vec<&mut Supervised> = match outcome {
        RunOutcome::Finished => {
            note("budget reached: stopping the actors");
            actors.iter_mut().collect()
        }
        RunOutcome::Interrupted => {
            note("stopping: SIGTERM to all children, waiting for the learner's final checkpoint");
            std::iter::once(learner).chain(actors.iter_mut()).collect()
        }
    };
    let timeout = match outcome {
        RunOutcome::Finished => ACTOR_STOP_TIMEOUT,
        RunOutcome::Interrupted => LEARNER_STOP_TIMEOUT,
    };
    let killed = stop_children(&mut all, libc::SIGTERM, timeout);
    if !killed.is_empty() {
        note(&format!(
            "killed {} after {} s: {}",
            killed.len(),
            timeout.as_secs(),
            killed.join(", ")
        ));
    }
}

/// Cleans the dead nodes the children left and reports what of the run is left in
/// shared memory: (services of this run, its /dev/shm entries).
fn check_shared_memory(
    names: &ServiceNames,
    shm_before: &BTreeSet<String>,
) -> Result<(Vec<String>, Vec<String>)> {
    let cleaned = cleanup_dead_nodes(CLEANUP_TIMEOUT)?;
    let Leftovers { services, files } = shared_memory::leftovers(names);
    let new_entries = shm_entries().difference(shm_before).count();
    note(&format!(
        "shared memory: {} dead node(s) cleaned; services of this run left: {}; /dev/shm entries of this run left: {}; new /dev/shm/iox2* entries since the start (any run): {}",
        cleaned.cleaned,
        services.len(),
        files.len(),
        new_entries
    ));
    Ok((services, files))
}

/// `learner eval` of a finished run with the protocol's defaults and the random
/// baseline beside it (the main job's final table).
fn evaluate_finished_run(run_dir: &Path) -> Result<()> {
    let eval_args = EvalArgs {
        run_dir: Some(run_dir.to_path_buf()),
        checkpoint: None,
        weights: None,
        expect_records: None,
        latest: false,
        validation: false,
        setting: Vec::new(),
        out: None,
        with_random: true,
        protocol: ProtocolArgs {
            episodes: DEFAULT_EPISODES,
            eval_seed: DEFAULT_EVAL_SEED,
            action_seed: 1,
            batch: DEFAULT_BATCH,
            scenes: None,
        },
    };
    crate::eval::command::eval_command(&eval_args)?;
    Ok(())
}
