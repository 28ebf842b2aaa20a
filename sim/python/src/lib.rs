//! `priornav._native`: the Rust half of the `priornav` Python package (its Python
//! half is `sim/python/python/priornav/`). The native part does the work: it builds
//! environments from names, steps them and writes observations into NumPy arrays
//! with the GIL released; the Python part declares the Gymnasium spaces, follows
//! Gymnasium's conventions and holds the documentation.
//!
//! # Layout
//! - [`spec`]: names (room, world, split, objects) into an environment's
//!   configuration and compiled scenes, cached per process.
//! - [`episode`]: one environment's episode stream, seeding and Gymnasium outcome.
//! - [`single`]: `Env`, one environment (fresh arrays per step).
//! - [`vector`]: `VecEnv`, N environments stepped in one call, in place.
//! - [`priors`]: the knowledge graph, word vectors and detector indices of a world.
//! - [`protocol`]: `eval_episodes` and `evaluate`, the evaluation protocol.
//! - [`errors`]: Python exceptions for bad input, and panics caught at the boundary.

use pyo3::prelude::*;

pub mod episode;
pub mod errors;
pub mod priors;
pub mod protocol;
pub mod single;
pub mod spec;
pub mod vector;

/// Panics on purpose, so the tests can check that a Rust panic reaches Python as a
/// `RuntimeError` and the interpreter lives on.
#[pyfunction]
fn _panic_for_tests() -> PyResult<()> {
    errors::guard(|| panic!("a deliberate panic (priornav._native._panic_for_tests)"))
}

/// The valid names of rooms, worlds, splits and object splits, for the Python
/// layer's registration and messages.
#[pyfunction]
fn names() -> Vec<(&'static str, Vec<&'static str>)> {
    vec![
        ("rooms", spec::room_names()),
        ("worlds", spec::world_names()),
        ("splits", vec!["train", "val", "test"]),
        ("objects", vec!["known", "novel"]),
        (
            "actions",
            sim::action::Action::ALL
                .iter()
                .map(|a| match a {
                    sim::action::Action::MoveAhead => "MoveAhead",
                    sim::action::Action::MoveBack => "MoveBack",
                    sim::action::Action::RotateLeft => "RotateLeft",
                    sim::action::Action::RotateRight => "RotateRight",
                    sim::action::Action::Stop => "Stop",
                })
                .collect(),
        ),
        (
            "categories",
            sim::catalog::Class::categories()
                .map(|c| c.name())
                .collect(),
        ),
    ]
}

/// `(history, frame_len, num_detectors, word_dim, num_actions, step_limit,
/// detector_classes)`.
type Layout = (usize, usize, usize, usize, usize, u32, Vec<&'static str>);

/// The observation sizes of an environment configuration: `(history, frame_len,
/// num_detectors, word_dim, num_actions, step_limit, detector_classes)`.
#[pyfunction]
#[pyo3(signature = (room, world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, stop=false, step_limit=None, history=4))]
#[allow(clippy::too_many_arguments)]
fn layout(
    room: String,
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
    stop: bool,
    step_limit: Option<u32>,
    history: usize,
) -> PyResult<Layout> {
    errors::guard(|| {
        let room = spec::parse_room(&room)?;
        let world = spec::parse_world(world.as_deref(), world_file, world_seed)?;
        let env = sim::env::EnvConfig {
            with_stop: stop,
            step_limit,
            history,
            world,
            ..sim::env::EnvConfig::default()
        };
        env.check().map_err(errors::invalid)?;
        let layout = sim::env::ObservationLayout::new(&env);
        let words = spec::name_vectors(&env.world)?;
        Ok((
            layout.history,
            layout.frame_len,
            layout.num_detectors,
            words.len() / sim::catalog::NUM_CATEGORIES,
            env.num_actions(),
            env.step_limit_for(room),
            env.world
                .detectors
                .classes()
                .into_iter()
                .map(|c| c.name())
                .collect(),
        ))
    })
}

/// The world's built-in name vectors, `[NUM_CATEGORIES, D]` (the observation's
/// `target_vector` rows; graph-node order).
#[pyfunction]
#[pyo3(signature = (world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED))]
fn word_vectors(
    py: Python<'_>,
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
) -> PyResult<Bound<'_, numpy::PyArray2<f32>>> {
    use numpy::PyArrayMethods;
    errors::guard(|| {
        let world = spec::parse_world(world.as_deref(), world_file, world_seed)?;
        let table = spec::name_vectors(&world)?;
        let dim = table.len() / sim::catalog::NUM_CATEGORIES;
        numpy::PyArray1::from_slice(py, &table).reshape([sim::catalog::NUM_CATEGORIES, dim])
    })
}

/// A world definition as JSON text: the `world` object of a run's config.json, the
/// format `world_file=` and `--world-file` read.
#[pyfunction]
#[pyo3(signature = (world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED))]
fn world_definition(
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
) -> PyResult<String> {
    errors::guard(|| {
        let world = spec::parse_world(world.as_deref(), world_file, world_seed)?;
        serde_json::to_string_pretty(&world).map_err(errors::internal)
    })
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<single::SingleEnv>()?;
    m.add_class::<vector::VecEnv>()?;
    m.add_function(wrap_pyfunction!(priors::priors, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::eval_episodes, m)?)?;
    m.add_function(wrap_pyfunction!(protocol::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(names, m)?)?;
    m.add_function(wrap_pyfunction!(layout, m)?)?;
    m.add_function(wrap_pyfunction!(word_vectors, m)?)?;
    m.add_function(wrap_pyfunction!(world_definition, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add("ResetNeeded", m.py().get_type::<errors::ResetNeeded>())?;
    m.add("DEFAULT_WORLD_SEED", sim::generator::DEFAULT_WORLD_SEED)?;
    m.add("DEFAULT_EVAL_SEED", sim::protocol::DEFAULT_EVAL_SEED)?;
    m.add("DEFAULT_EPISODES", sim::protocol::DEFAULT_EPISODES)?;
    Ok(())
}
