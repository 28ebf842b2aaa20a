//! The shared memory a run's iceoryx2 services occupy: what they will map (checked
//! before a run starts, because tmpfs maps segments sparsely and an oversized run
//! would start and then die of SIGBUS at its first write past the limit), and what a
//! run left behind after it stopped.
//!
//! iceoryx2 names a service's files after the hash of the service name, not the name,
//! so [`service_hashes`] computes them exactly as iceoryx2 does; matching on them is
//! precise even while other runs create and remove their own entries.

use super::services::{Ipc, ServiceNames};
use crate::run_config::RunConfig;
use iceoryx2::prelude::{MessagingPattern, ServiceName};
use iceoryx2::service::Service as _;
use iceoryx2::service::service_hash::ServiceHash;
use std::collections::BTreeSet;
use std::path::Path;

/// Where iceoryx2 keeps its shared memory on Linux.
pub const SHARED_MEMORY_DIR: &str = "/dev/shm";
/// The prefix of every file iceoryx2 creates there.
const ICEORYX_PREFIX: &str = "iox2";

/// The shared memory a run's services map, by part (iceoryx2 preallocates every
/// sample a port may ever hold; [`super::TransportConfig`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SharedMemoryNeed {
    /// Actor processes, each with a trajectory publisher.
    pub actors: usize,
    /// One actor's queues on the trajectory service (trajectories, or gradients in an
    /// actor-gradients run), bytes.
    pub per_actor: u64,
    /// The learner's weights publisher, bytes.
    pub weights: u64,
}

impl SharedMemoryNeed {
    pub fn total(&self) -> u64 {
        self.actors as u64 * self.per_actor + self.weights
    }
}

/// What `cfg`'s services will map in shared memory.
pub fn shared_memory_bytes(cfg: &RunConfig) -> anyhow::Result<SharedMemoryNeed> {
    let model = crate::setup::model_for_run(cfg)?;
    let dims = model.dims();
    let layout = super::TrajectoryLayout::new(
        cfg.rollout,
        cfg.envs,
        dims.visual_len,
        dims.detections_len(),
    )?;
    let transport = cfg.runtime.transport_config();
    Ok(SharedMemoryNeed {
        actors: cfg.runtime.actors,
        per_actor: if cfg.runtime.actor_gradients {
            let payload = super::gradient_payload_len(model.layout().len());
            transport.rollout_message_memory_bytes(payload) as u64
        } else {
            transport.trajectory_memory_bytes(&layout) as u64
        },
        weights: transport.weights_memory_bytes(model.layout().len()) as u64,
    })
}

/// The error to stop with when `need` does not fit in `free` bytes of shared memory;
/// `None` when it fits.
pub fn shared_memory_shortfall(need: &SharedMemoryNeed, free: u64) -> Option<String> {
    const MIB: f64 = 1024.0 * 1024.0;
    (need.total() > free).then(|| {
        format!(
            "the run's shared memory needs {:.0} MiB ({} actor(s) x {:.1} MiB of trajectory \
             queues + {:.1} MiB of weights), but {SHARED_MEMORY_DIR} has {:.0} MiB free: \
             enlarge it (in Docker `--shm-size=1g`; else `mount -o remount,size=1G \
             {SHARED_MEMORY_DIR}`), or train with fewer --actors or --envs",
            need.total() as f64 / MIB,
            need.actors,
            need.per_actor as f64 / MIB,
            need.weights as f64 / MIB,
            free as f64 / MIB
        )
    })
}

/// The error to stop with when `cfg`'s services do not fit in the shared memory that
/// is free now; `None` when they fit or the free space cannot be asked.
pub fn shared_memory_problem(cfg: &RunConfig) -> anyhow::Result<Option<String>> {
    let Some(free) = free_bytes(Path::new(SHARED_MEMORY_DIR)) else {
        return Ok(None);
    };
    Ok(shared_memory_shortfall(&shared_memory_bytes(cfg)?, free))
}

/// Bytes an unprivileged process may still allocate on the filesystem at `path`, or
/// `None` when it cannot be asked (no such directory).
fn free_bytes(path: &Path) -> Option<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c_path = std::ffi::CString::new(path.as_os_str().as_bytes()).ok()?;
    let mut stats = std::mem::MaybeUninit::<libc::statvfs>::uninit();
    // SAFETY: `c_path` is a valid NUL-terminated string and `stats` is writable
    // memory of the right type; statvfs fills it completely when it returns 0.
    let status = unsafe { libc::statvfs(c_path.as_ptr(), stats.as_mut_ptr()) };
    if status != 0 {
        return None;
    }
    // SAFETY: statvfs returned 0, so `stats` is initialised.
    let stats = unsafe { stats.assume_init() };
    // The field types differ between targets (u32 on 32-bit ones).
    #[allow(clippy::unnecessary_cast)]
    Some(stats.f_bavail as u64 * stats.f_frsize as u64)
}

/// Names of the iceoryx2 files in [`SHARED_MEMORY_DIR`].
pub fn shm_entries() -> BTreeSet<String> {
    let Ok(entries) = std::fs::read_dir(SHARED_MEMORY_DIR) else {
        return BTreeSet::new();
    };
    entries
        .filter_map(|entry| entry.ok()?.file_name().into_string().ok())
        .filter(|name| name.starts_with(ICEORYX_PREFIX))
        .collect()
}

/// The iceoryx2 hashes of a run's two publish-subscribe services, as they appear in
/// the names of their files.
pub fn service_hashes(names: &ServiceNames) -> Vec<String> {
    [&names.trajectories, &names.weights]
        .into_iter()
        .filter_map(|name| ServiceName::new(name).ok())
        .map(|service| {
            ServiceHash::new::<<Ipc as iceoryx2::service::Service>::ServiceNameHasher>(
                &service,
                MessagingPattern::PublishSubscribe,
            )
            .as_str()
            .to_string()
        })
        .collect()
}

/// Which of a run's services iceoryx2 still reports as existing (by name).
pub fn existing_services(names: &ServiceNames) -> Vec<String> {
    let config = iceoryx2::config::Config::global_config();
    [&names.trajectories, &names.weights]
        .into_iter()
        .filter(|name| {
            ServiceName::new(name).is_ok_and(|service| {
                Ipc::does_exist(&service, config, MessagingPattern::PublishSubscribe)
                    .unwrap_or(false)
            })
        })
        .cloned()
        .collect()
}

/// What a stopped run left in shared memory (both should be empty).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Leftovers {
    /// The run's services iceoryx2 still reports.
    pub services: Vec<String>,
    /// [`SHARED_MEMORY_DIR`] entries carrying the run's service hashes.
    pub files: Vec<String>,
}

/// What a run's services left behind.
pub fn leftovers(names: &ServiceNames) -> Leftovers {
    let hashes = service_hashes(names);
    Leftovers {
        services: existing_services(names),
        files: shm_entries()
            .into_iter()
            .filter(|entry| hashes.iter().any(|hash| entry.contains(hash.as_str())))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_two_services_of_a_run_have_distinct_hashes_that_differ_between_runs() {
        let a = service_hashes(&ServiceNames::for_run("hash-run-a").unwrap());
        let b = service_hashes(&ServiceNames::for_run("hash-run-b").unwrap());
        assert_eq!(a.len(), 2);
        assert_ne!(a[0], a[1]);
        assert!(a.iter().all(|hash| !b.contains(hash)));
        // A run that never existed left nothing.
        let names = ServiceNames::for_run("never-started-run").unwrap();
        assert_eq!(leftovers(&names), Leftovers::default());
    }
}
