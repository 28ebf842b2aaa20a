//! Where a process's time goes: a [`Stopwatch`] that is always running one named
//! part (switching parts costs one clock read), and the [`TimeBreakdown`] it adds up
//! to, which each training process writes into its run directory
//! (`timing/<process>.json`, see [`crate::run_dir::RunDir::timing_path`]) so that
//! `learner train` can print every process's breakdown at the end.

use learning::update::{PhaseMarks, UpdatePhase};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Seconds per part of one process's life, and the wall time they add up to.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TimeBreakdown {
    /// `learner`, `actor-0`, `serial`, ...
    pub process: String,
    /// Wall time since the stopwatch started.
    pub wall_s: f64,
    /// Frames this process trained on (learner) or produced (actor) meanwhile.
    pub frames: u64,
    /// Seconds per part; they sum to `wall_s`.
    pub parts: BTreeMap<String, f64>,
    /// CPU time of the whole process (user + system, all threads) since it started;
    /// parts are wall time, so on a busy machine this is what the process cost.
    /// Breakdowns written before it was recorded read 0.
    #[serde(default)]
    pub cpu_s: f64,
    /// Cores this process could run on (its CPU affinity); 0 in breakdowns written
    /// before it was recorded.
    #[serde(default)]
    pub cores: usize,
    /// CPU seconds per part of the one thread that ran the stopwatch (the actor's or
    /// the serial trainer's loop; the learner's main thread, not its update pool).
    /// Beside a part's wall seconds, it tells work from waiting for a core: a part
    /// whose wall time is twice its CPU time spent half of it descheduled. Empty in
    /// breakdowns written before it was recorded.
    #[serde(default)]
    pub thread_cpu_parts: BTreeMap<String, f64>,
}

/// CPU time the calling thread has used so far (user + system), seconds; 0 if the
/// system cannot tell.
pub fn thread_cpu_s() -> f64 {
    let mut time = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `time` is a valid, writable timespec; clock_gettime only writes it.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut time) };
    if status != 0 {
        return 0.0;
    }
    time.tv_sec as f64 + time.tv_nsec as f64 * 1e-9
}

/// CPU time this process has used so far (user + system, every thread), seconds; 0
/// if the system cannot tell.
pub fn process_cpu_s() -> f64 {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::uninit();
    // SAFETY: `usage` is writable memory of the right type; getrusage fills it
    // completely when it returns 0.
    let status = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) };
    if status != 0 {
        return 0.0;
    }
    // SAFETY: getrusage returned 0, so `usage` is initialised.
    let usage = unsafe { usage.assume_init() };
    let seconds = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    seconds(usage.ru_utime) + seconds(usage.ru_stime)
}

impl TimeBreakdown {
    /// One line: `learner 61.2 s, 3,465 frames/s: backward 24.1 s (39%), ...`, parts
    /// largest first.
    pub fn line(&self) -> String {
        let mut parts: Vec<(&String, &f64)> = self.parts.iter().collect();
        parts.sort_by(|a, b| b.1.total_cmp(a.1));
        let wall = self.wall_s.max(1e-9);
        let shown: Vec<String> = parts
            .iter()
            .filter(|(_, s)| **s > 0.0)
            .map(|(name, s)| {
                let share = 100.0 * **s / wall;
                match self.thread_cpu_parts.get(*name) {
                    // Only where the thread waited for a core a noticeable part of it.
                    Some(cpu) if **s > 0.1 && *cpu < 0.9 * **s => {
                        format!("{name} {s:.1} s ({share:.0}%, on a core {cpu:.1} s)")
                    }
                    _ => format!("{name} {s:.1} s ({share:.0}%)"),
                }
            })
            .collect();
        format!(
            "{} {:.1} s, {:.0} frames/s: {}",
            self.process,
            self.wall_s,
            self.frames as f64 / wall,
            shown.join(", ")
        )
    }

    /// Writes the breakdown as JSON, atomically (a reader never sees half a file).
    pub fn save(&self, path: &Path) -> std::io::Result<()> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir)?;
        }
        let mut temporary = path.as_os_str().to_owned();
        temporary.push(".tmp");
        let json = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&temporary, json)?;
        std::fs::rename(&temporary, path)
    }

    /// Reads a breakdown written by [`TimeBreakdown::save`].
    pub fn load(path: &Path) -> Result<TimeBreakdown, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("malformed {}: {e}", path.display()))
    }
}

/// Adds wall time, and the CPU time of the thread that drives it, to named parts:
/// exactly one part runs at any moment, from [`Stopwatch::start`] on. Use it from one
/// thread only (its CPU clock is that thread's).
#[derive(Debug)]
pub struct Stopwatch {
    process: String,
    started: Instant,
    current: &'static str,
    since: Instant,
    cpu_since: f64,
    parts: BTreeMap<&'static str, Duration>,
    cpu_parts: BTreeMap<&'static str, f64>,
}

impl Stopwatch {
    /// Starts timing `process` in part `first`.
    pub fn start(process: &str, first: &'static str) -> Stopwatch {
        let now = Instant::now();
        Stopwatch {
            process: process.to_string(),
            started: now,
            current: first,
            since: now,
            cpu_since: thread_cpu_s(),
            parts: BTreeMap::new(),
            cpu_parts: BTreeMap::new(),
        }
    }

    /// Ends the running part and starts `part`.
    pub fn switch(&mut self, part: &'static str) {
        // The CPU clock is a system call, and a preemption that came due during the
        // ending part takes effect as it returns: read the wall clock after it, so
        // the wait for a core is charged to the part that used up the time slice,
        // not to the one starting here.
        let cpu = thread_cpu_s();
        let now = Instant::now();
        *self.parts.entry(self.current).or_default() += now - self.since;
        *self.cpu_parts.entry(self.current).or_default() += (cpu - self.cpu_since).max(0.0);
        self.current = part;
        self.since = now;
        self.cpu_since = cpu;
    }

    /// The breakdown so far (the running part counted up to now), with `frames`.
    pub fn breakdown(&self, frames: u64) -> TimeBreakdown {
        let now = Instant::now();
        let mut parts: BTreeMap<String, f64> = self
            .parts
            .iter()
            .map(|(name, d)| (name.to_string(), d.as_secs_f64()))
            .collect();
        *parts.entry(self.current.to_string()).or_default() += (now - self.since).as_secs_f64();
        let mut thread_cpu_parts: BTreeMap<String, f64> = self
            .cpu_parts
            .iter()
            .map(|(name, s)| (name.to_string(), *s))
            .collect();
        *thread_cpu_parts
            .entry(self.current.to_string())
            .or_default() += (thread_cpu_s() - self.cpu_since).max(0.0);
        TimeBreakdown {
            process: self.process.clone(),
            wall_s: (now - self.started).as_secs_f64(),
            frames,
            parts,
            cpu_s: process_cpu_s(),
            cores: std::thread::available_parallelism().map_or(0, |n| n.get()),
            thread_cpu_parts,
        }
    }
}

/// The update's phases become parts of the same names.
impl PhaseMarks for Stopwatch {
    fn enter(&mut self, phase: UpdatePhase) {
        self.switch(phase.name());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parts_add_up_to_the_wall_time_and_the_line_names_the_largest_first() {
        let mut watch = Stopwatch::start("learner", "waiting");
        std::thread::sleep(Duration::from_millis(20));
        watch.switch("backward");
        std::thread::sleep(Duration::from_millis(40));
        watch.switch("waiting");
        let breakdown = watch.breakdown(1000);
        let sum: f64 = breakdown.parts.values().sum();
        assert!((sum - breakdown.wall_s).abs() < 1e-6, "{breakdown:?}");
        assert!(breakdown.parts["backward"] >= 0.04);
        assert!(breakdown.parts["waiting"] >= 0.02);
        let line = breakdown.line();
        assert!(line.starts_with("learner "), "{line}");
        // Largest first (backward, usually; a loaded machine can oversleep the 20 ms
        // more than the 40 ms, so the order is checked against the measured parts).
        let backward_first = line.find("backward").unwrap() < line.find("waiting").unwrap();
        assert_eq!(
            backward_first,
            breakdown.parts["backward"] >= breakdown.parts["waiting"],
            "{line}"
        );
    }

    /// Works until `clock` reads `seconds` more than it did: a state, reached however
    /// busy the machine (the wall-time bound is only there should the clock never
    /// move; the callers' assertions then fail).
    fn spin_for_cpu(clock: fn() -> f64, seconds: f64) {
        let from = clock();
        let mut x = 0u64;
        let spin = Instant::now();
        while clock() < from + seconds && spin.elapsed() < Duration::from_secs(600) {
            for _ in 0..100_000 {
                x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
            }
        }
    }

    #[test]
    fn the_breakdown_carries_the_cpu_time_spent() {
        let watch = Stopwatch::start("serial", "working");
        let before = process_cpu_s();
        spin_for_cpu(process_cpu_s, 0.02);
        let breakdown = watch.breakdown(1);
        assert!(breakdown.cpu_s >= before + 0.02, "{breakdown:?}, {before}");
        // Written before cpu_s existed: reads 0.
        let old: TimeBreakdown =
            serde_json::from_str(r#"{"process":"actor-0","wall_s":1.0,"frames":2,"parts":{}}"#)
                .unwrap();
        assert_eq!(old.cpu_s, 0.0);
    }

    /// CPU seconds a helper thread works while the stopwatch's thread waits for it.
    const HELPER_WORK_S: f64 = 0.15;

    #[test]
    fn each_part_has_the_cpu_time_of_its_thread_and_the_line_names_time_spent_off_a_core() {
        let mut watch = Stopwatch::start("actor-0", "waiting");
        // Blocked on a helper that works HELPER_WORK_S of CPU time of its own: the
        // wait lasts at least that long on any machine (a thread's CPU time never
        // exceeds its wall time), and the waiting thread itself uses next to no CPU,
        // however loaded the machine (a blocked thread is not charged for the wait).
        std::thread::spawn(|| spin_for_cpu(thread_cpu_s, HELPER_WORK_S))
            .join()
            .unwrap();
        watch.switch("inference");
        spin_for_cpu(thread_cpu_s, 0.02);
        let breakdown = watch.breakdown(1);
        let (wall, cpu) = (&breakdown.parts, &breakdown.thread_cpu_parts);
        assert!(cpu["inference"] >= 0.02, "{breakdown:?}");
        assert!(
            cpu["inference"] <= wall["inference"] + 1e-3,
            "{breakdown:?}"
        );
        assert!(wall["waiting"] >= HELPER_WORK_S, "{breakdown:?}");
        // Waiting, the thread used a small part of the helper's work: its own CPU
        // time, not the wait's wall time.
        assert!(cpu["waiting"] < HELPER_WORK_S / 2.0, "{breakdown:?}");
        // The line shows the waiting part with the time it was on a core, as it
        // is for every part of over 0.1 s that spent a tenth of it off a core.
        let line = breakdown.line();
        let share = 100.0 * wall["waiting"] / breakdown.wall_s;
        let waiting = format!(
            "waiting {:.1} s ({share:.0}%, on a core {:.1} s)",
            wall["waiting"], cpu["waiting"]
        );
        assert!(line.contains(&waiting), "{line} (expected {waiting:?})");
        // Written before thread_cpu_parts existed: reads empty.
        let old: TimeBreakdown =
            serde_json::from_str(r#"{"process":"actor-0","wall_s":1.0,"frames":2,"parts":{}}"#)
                .unwrap();
        assert!(old.thread_cpu_parts.is_empty());
    }

    #[test]
    fn a_saved_breakdown_reads_back() {
        let dir = tempfile::Builder::new()
            .prefix("timing-")
            .tempdir()
            .unwrap();
        let path = dir.path().join("timing").join("actor-0.json");
        let breakdown = TimeBreakdown {
            process: "actor-0".into(),
            wall_s: 2.0,
            frames: 64,
            parts: [
                ("inference".to_string(), 1.5),
                ("stepping".to_string(), 0.5),
            ]
            .into(),
            cpu_s: 1.25,
            cores: 2,
            thread_cpu_parts: [("inference".to_string(), 1.0)].into(),
        };
        breakdown.save(&path).unwrap();
        assert_eq!(TimeBreakdown::load(&path).unwrap(), breakdown);
        std::fs::write(&path, "{").unwrap();
        assert!(
            TimeBreakdown::load(&path)
                .unwrap_err()
                .contains("actor-0.json")
        );
    }
}
