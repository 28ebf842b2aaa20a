//! Shared helpers of the actor tests: tiny run configs in temporary run directories,
//! unique run ids, and a stand-in learner built on `runtime::transport` directly.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use learning::loss::ReturnMode;
use learning::model::ModelKind;
use runtime::run_config::{Preset, RunConfig, RuntimeConfig};
use runtime::transport::{
    Expectation, ReceivedTrajectory, ServiceNames, Services, TrajectoryLayout,
    TrajectorySubscriber, TransportNode, ValueDomain, WeightsExpectation, WeightsPublisher,
    open_services,
};
use sim::RoomType;
use sim::env::ObservationLayout;
use sim::graph::GraphVariant;

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A run id no other test (or test process) uses.
pub fn unique_run_id(test: &str) -> String {
    format!(
        "actor-test-{}-{test}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::SeqCst)
    )
}

/// A temporary run directory with a written `config.json`; removed on drop.
pub struct TestRun {
    pub dir: PathBuf,
    pub cfg: RunConfig,
    /// Removes `dir` when the run drops (pass or fail).
    _dir: tempfile::TempDir,
}

impl TestRun {
    /// A tiny run (kitchen, compact preset, `envs` x `rollout`) of `model` with a fresh
    /// run id, its `config.json` written.
    pub fn new(test: &str, model: ModelKind, envs: usize, rollout: usize) -> TestRun {
        let run_id = unique_run_id(test);
        let temp = tempfile::Builder::new()
            .prefix(&format!("{run_id}-"))
            .tempdir()
            .unwrap();
        let dir = temp.path().to_path_buf();
        let cfg = RunConfig {
            room: RoomType::Kitchen,
            model,
            preset: Preset::Compact,
            sizes: Preset::Compact.sizes(),
            frames: 1_000_000_000,
            envs,
            rollout,
            with_stop: false,
            seed: 1,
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
            run_dir: dir.clone(),
            log_every_s: 1.0,
            learner_threads: 1,
            runtime: RuntimeConfig {
                run_id,
                ..RuntimeConfig::default()
            },
            provenance: None,
        };
        std::fs::write(
            dir.join("config.json"),
            serde_json::to_string_pretty(&cfg).unwrap(),
        )
        .unwrap();
        TestRun {
            dir,
            cfg,
            _dir: temp,
        }
    }

    /// Where a spawned actor's stderr goes.
    pub fn log_path(&self, name: &str) -> PathBuf {
        self.dir.join(format!("{name}.log"))
    }
}

/// What the learner expects of this run's messages, derived independently of the
/// actor crate (from the run's model and environment configuration).
pub fn expectations(cfg: &RunConfig) -> (Expectation, WeightsExpectation, Vec<f32>) {
    let model = runtime::setup::model_for_run(cfg).unwrap();
    let env = runtime::setup::env_config(cfg.with_stop, &cfg.world);
    let observation = ObservationLayout::new(&env);
    let layout = TrajectoryLayout::new(
        cfg.rollout,
        cfg.envs,
        observation.visual_len,
        observation.scores_len,
    )
    .unwrap();
    let hash = model.layout().layout_hash();
    (
        Expectation {
            layout_hash: hash,
            layout,
            num_actions: env.num_actions() as u32,
            domain: ValueDomain::navigation(env.num_actions() as usize),
        },
        WeightsExpectation {
            layout_hash: hash,
            len: model.layout().len(),
        },
        model.initial_params(3),
    )
}

/// The test playing the learner: a trajectory subscriber and a weights publisher on
/// the run's services.
pub struct FakeLearner {
    pub subscriber: TrajectorySubscriber,
    pub weights: WeightsPublisher,
    pub services: Services,
    /// Dropped last.
    pub node: TransportNode,
}

impl FakeLearner {
    pub fn new(cfg: &RunConfig, expectation: Expectation, weights: WeightsExpectation) -> Self {
        let node = TransportNode::create(&format!("fake-learner-{}", std::process::id())).unwrap();
        let names = ServiceNames::for_run(&cfg.runtime.run_id).unwrap();
        let services = open_services(&node, &names, &cfg.runtime.transport_config()).unwrap();
        let subscriber = services.trajectory_subscriber(expectation).unwrap();
        let weights = services.weights_publisher(weights).unwrap();
        FakeLearner {
            subscriber,
            weights,
            services,
            node,
        }
    }

    /// The next trajectory within `timeout`, delivering weights history to late
    /// actors while it waits (as the real learner loop does every cycle).
    pub fn receive_within(&self, timeout: Duration) -> Option<ReceivedTrajectory> {
        let start = Instant::now();
        while start.elapsed() < timeout {
            self.weights.update_connections().unwrap();
            if let Some(sample) = self.subscriber.receive().unwrap() {
                return Some(sample);
            }
            self.node.wait(Duration::from_millis(1));
        }
        None
    }
}

/// Polls `ready` every 50 ms for at most `timeout`.
pub fn wait_until(timeout: Duration, mut ready: impl FnMut() -> bool) -> bool {
    let start = Instant::now();
    while start.elapsed() < timeout {
        if ready() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    ready()
}

/// The text of a log file (empty if it does not exist yet).
pub fn read_log(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_default()
}
