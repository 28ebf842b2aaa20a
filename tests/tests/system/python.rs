//! The Python package's test suite (`sim/python/tests/`, pytest), run from the README's
//! one test command. It reuses the workspace's build: the extension module is the
//! cdylib `cargo test --workspace --release` has just built (`libpriornav_native.so`,
//! laid out with the package's Python sources as the wheel lays them out), so nothing
//! is compiled twice. The Python packages come from the registry into a virtual
//! environment of the test's own under `target/python-tests/`, pinned by
//! `sim/python/requirements-test.txt` and kept between runs (keyed by that file's
//! content); nothing is installed by hand.
//!
//! The test also steps `sim::env::Env` itself for a few seeded episodes and hands
//! them to pytest, which checks that the Python environment gives the same
//! observations, rewards and endings (`test_a_python_episode_equals_the_rust_envs`).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use sim::RoomType;
use sim::action::Action;
use sim::env::{EnvConfig, ObjectSplit, TaskSampler};
use sim::generator::Split;
use sim::seeds::splitmix64;
use sim::world::{WorldConfig, WorldVersion};
use std::path::{Path, PathBuf};
use std::process::Command;
use system_tests::{binaries, target_dir, workspace_root};

/// The binding's documented seeding (`sim/python/src/episode.rs`): the episode draw
/// from ChaCha8(seed), the detector noise from SplitMix64(seed ^ this tag).
const NOISE_TAG: u64 = 0x7079_6e61_765f_6e73;

/// The interpreter PyO3's build script configured the extension for (`PYO3_PYTHON`,
/// else `python3`), which the virtual environment is made from.
fn python() -> String {
    std::env::var("PYO3_PYTHON").unwrap_or_else(|_| "python3".to_string())
}

fn run(command: &mut Command, what: &str) -> String {
    let output = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start {command:?}: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        output.status.success(),
        "{what} failed ({}):\n{text}",
        output.status
    );
    text
}

/// A virtual environment with the pinned packages, made once per requirements file
/// (in a temporary directory, then renamed into place, so that concurrent test
/// processes never see half of one).
fn virtual_environment(root: &Path) -> PathBuf {
    let requirements = root.join("sim/python/requirements-test.txt");
    let pins = std::fs::read(&requirements).unwrap();
    let key = pins.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3)
    });
    let dir = target_dir().join("python-tests");
    let venv = dir.join(format!("venv-{key:016x}"));
    if venv.join("ready").exists() {
        return venv;
    }
    std::fs::create_dir_all(&dir).unwrap();
    let building = tempfile::tempdir_in(&dir).unwrap();
    let staging = building.path().join("venv");
    run(
        Command::new(python()).args(["-m", "venv"]).arg(&staging),
        "creating the test's virtual environment",
    );
    run(
        Command::new(staging.join("bin/python"))
            .args([
                "-m",
                "pip",
                "install",
                "--quiet",
                "--disable-pip-version-check",
                "--no-deps",
                "-r",
            ])
            .arg(requirements.as_os_str()),
        "installing sim/python/requirements-test.txt from the registry",
    );
    std::fs::write(staging.join("ready"), pins.as_slice()).unwrap();
    // Moved into place whole (the test runs the environment as `bin/python -m`,
    // which finds its packages from its own location); another test process may
    // have won the race, and then its environment is used.
    if std::fs::rename(&staging, &venv).is_err() {
        assert!(
            venv.join("ready").exists(),
            "cannot move {} into place",
            staging.display()
        );
    }
    venv
}

/// The package as a wheel installs it: `priornav/*.py` and the workspace's cdylib as
/// `priornav/_native.abi3.so`, in a directory of its own. The cdylib is the one the
/// test command builds, in `target/release/deps/` (cargo copies a library up to
/// `target/release/` only when it is asked for by name, as `cargo build` does).
fn install_package(root: &Path, into: &Path) {
    let library = target_dir()
        .join("release/deps")
        .join(if cfg!(target_os = "macos") {
            "libpriornav_native.dylib"
        } else {
            "libpriornav_native.so"
        });
    assert!(
        library.exists(),
        "{} is missing: `cargo test --workspace --release` builds it",
        library.display()
    );
    let package = into.join("priornav");
    std::fs::create_dir_all(&package).unwrap();
    for entry in std::fs::read_dir(root.join("sim/python/python/priornav")).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            std::fs::copy(&path, package.join(path.file_name().unwrap())).unwrap();
        }
    }
    std::fs::copy(&library, package.join("_native.abi3.so")).unwrap();
}

/// A few episodes stepped by `sim::env::Env` with the binding's seeding, as JSON.
fn rust_episodes() -> serde_json::Value {
    let cases = [
        (RoomType::Kitchen, WorldVersion::V2, false, 3u64),
        (
            RoomType::Bathroom,
            WorldVersion::AnchorSpreadBathroom,
            true,
            5,
        ),
        (RoomType::LivingRoom, WorldVersion::V1, false, 8),
        (RoomType::Bedroom, WorldVersion::Anchor, true, 13),
    ];
    let world_seed = sim::generator::DEFAULT_WORLD_SEED;
    let mut out = Vec::new();
    for (room, version, stop, seed) in cases {
        let world = WorldConfig::of_version(version, world_seed);
        let cfg = EnvConfig {
            with_stop: stop,
            world: world.clone(),
            ..EnvConfig::default()
        };
        let mut sampler =
            TaskSampler::generate(room, Split::Train, ObjectSplit::Known, world_seed, &world)
                .unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut env = sim::env::Env::new(&cfg, splitmix64(seed ^ NOISE_TAG));
        let (scene, target) = sampler.draw(&mut rng);
        env.reset(scene, target, &mut rng).unwrap();
        let layout = env.layout();
        let (mut visual, mut scores) = (vec![0.0; layout.visual_len], vec![0.0; layout.scores_len]);
        let actions = Action::action_set(stop);
        let mut steps = Vec::new();
        for t in 0..80u64 {
            env.write_observation(&mut visual, &mut scores);
            let action = actions[(splitmix64(seed ^ t) % actions.len() as u64) as usize];
            let outcome = env.step(action);
            steps.push(json!({
                "visual": visual, "scores": scores, "action": action.index(),
                "reward": outcome.reward, "done": outcome.done, "success": outcome.success,
            }));
            if outcome.done {
                break;
            }
        }
        env.write_observation(&mut visual, &mut scores);
        steps.push(json!({"visual": visual, "scores": scores, "action": null}));
        out.push(json!({
            "room": room.slug(), "world": version.name(), "stop": stop, "seed": seed,
            "scene_index": env.world().unwrap().scene().index, "target": target.name(),
            "shortest": env.shortest_path_len(), "steps": steps,
        }));
    }
    serde_json::Value::Array(out)
}

#[test]
fn the_python_package_passes_its_pytest_suite() {
    let root = workspace_root();
    let learner = binaries().learner.clone();
    let venv = virtual_environment(&root);
    let work = tempfile::tempdir().unwrap();
    install_package(&root, &work.path().join("site"));
    let episodes = work.path().join("rust-episodes.json");
    std::fs::write(&episodes, rust_episodes().to_string()).unwrap();
    let report = run(
        Command::new(venv.join("bin/python"))
            .args([
                "-m",
                "pytest",
                "-q",
                "-p",
                "no:cacheprovider",
                "-W",
                "ignore::DeprecationWarning",
            ])
            .arg(root.join("sim/python/tests"))
            .current_dir(work.path())
            .env("PYTHONPATH", work.path().join("site"))
            .env("PYTHONDONTWRITEBYTECODE", "1")
            .env("PRIORNAV_LEARNER", learner.as_os_str())
            .env("PRIORNAV_RUST_EPISODES", episodes.as_os_str()),
        "pytest sim/python/tests",
    );
    // pytest's closing line, e.g. "61 passed in 40.1s", in the test's output.
    println!("{}", report.lines().last().unwrap_or_default());
    assert!(
        !report.contains(" skipped"),
        "no test may be skipped here:\n{report}"
    );
}
