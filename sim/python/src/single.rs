//! `_native.Env`: one environment for `priornav.PriorNavEnv` (the `gymnasium.Env`).
//! Every reset and step returns fresh arrays (Gymnasium's checker requires that no
//! returned observation is reused), written once from the world's tables.

use crate::episode::{Episodes, StepRefused, Transition};
use crate::errors::{ResetNeeded, guard, internal, invalid, value_error};
use crate::spec::{Spec, SpecArgs};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayMethods};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyInt, PyTuple};
use sim::action::Action;
use sim::catalog::Class;
use sim::render::ScenePicture;
use sim::scene::Cell;
use std::sync::Arc;

/// The observation dict of `episodes`' current state, in new arrays.
pub fn observation<'py>(
    py: Python<'py>,
    spec: &Spec,
    episodes: &mut Episodes,
) -> PyResult<Bound<'py, PyDict>> {
    let layout = spec.layout;
    let c = layout.num_detectors;
    // SAFETY (all four): the arrays are new, C-contiguous and ours alone; every
    // element is written by `write_observation` before Python sees them.
    let visual = unsafe { PyArray2::<f32>::new(py, [layout.history, layout.frame_len], false) };
    let scores = unsafe { PyArray1::<f32>::new(py, [c], false) };
    let geometry = unsafe { PyArray2::<f32>::new(py, [3, c], false) };
    let target_vector = unsafe { PyArray1::<f32>::new(py, [spec.word_dim], false) };
    let target = unsafe {
        episodes.write_observation(
            spec,
            visual.as_slice_mut().map_err(internal)?,
            scores.as_slice_mut().map_err(internal)?,
            geometry.as_slice_mut().map_err(internal)?,
            target_vector.as_slice_mut().map_err(internal)?,
        )
    };
    let obs = PyDict::new(py);
    obs.set_item(intern!(py, "visual"), visual)?;
    obs.set_item(intern!(py, "scores"), scores)?;
    obs.set_item(intern!(py, "detector_geometry"), geometry)?;
    obs.set_item(intern!(py, "target"), target)?;
    obs.set_item(intern!(py, "target_vector"), target_vector)?;
    Ok(obs)
}

/// The info dict: success, scene index, target (index and name), L, steps, and the
/// SPL on the step that ends the episode.
pub fn info<'py>(
    py: Python<'py>,
    episodes: &Episodes,
    success: bool,
    spl: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let facts = episodes.info();
    let info = PyDict::new(py);
    info.set_item(intern!(py, "success"), success)?;
    info.set_item(intern!(py, "scene_index"), facts.scene_index)?;
    info.set_item(intern!(py, "target"), facts.target.index())?;
    info.set_item(intern!(py, "target_name"), facts.target.name())?;
    info.set_item(intern!(py, "shortest_path_length"), facts.shortest)?;
    info.set_item(intern!(py, "steps"), facts.steps)?;
    if let Some(spl) = spl {
        info.set_item(intern!(py, "spl"), spl)?;
    }
    Ok(info)
}

/// The top-down picture of `episodes`' current state, `[height, width, 3]` uint8.
pub fn picture<'py>(
    py: Python<'py>,
    spec: &Spec,
    episodes: &Episodes,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let env = episodes.env();
    let (Some(world), Some(pose)) = (env.world(), env.pose()) else {
        return Err(ResetNeeded::new_err("call reset() before render()"));
    };
    let cfg = &spec.env.world;
    let facts = episodes.info();
    let picture = ScenePicture::new(world.scene())
        .with_agent(pose.cell, pose.heading)
        .with_fov(cfg.fov_deg, cfg.visibility_m)
        .with_target(facts.target)
        .with_path(episodes.path().to_vec())
        .with_title(format!(
            "{} {}: find {}, step {} (L = {})",
            spec.room,
            facts.scene_index,
            facts.target.name(),
            facts.steps,
            facts.shortest
        ));
    let (rgb, width, height) = py
        .detach(|| sim::render::render_scene_rgb(&picture))
        .map_err(internal)?;
    PyArray1::from_vec(py, rgb).reshape([height as usize, width as usize, 3])
}

/// The action index `action` names: a Python or NumPy integer in `0..num_actions`.
pub fn parse_action(action: &Bound<'_, PyAny>, with_stop: bool) -> PyResult<Action> {
    let set = Action::action_set(with_stop);
    let names = || {
        set.iter()
            .enumerate()
            .map(|(i, a)| format!("{i} {a:?}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    if action.is_instance_of::<PyBool>() {
        return Err(value_error(format!(
            "action must be an integer in 0..{} ({}), got the bool {action}",
            set.len(),
            names()
        )));
    }
    let out_of_range = |index: &dyn std::fmt::Display| {
        value_error(format!(
            "action {index} is out of range: the action space is Discrete({}) ({})",
            set.len(),
            names()
        ))
    };
    if action.is_instance_of::<PyInt>() && action.extract::<i64>().is_err() {
        return Err(out_of_range(action));
    }
    let index: i64 = action.extract().map_err(|_| {
        let type_name = action
            .get_type()
            .name()
            .map_or_else(|_| "?".to_string(), |n| n.to_string());
        value_error(format!(
            "action must be an integer in 0..{} ({}), got {} of type {type_name}",
            set.len(),
            names(),
            action
                .repr()
                .map_or_else(|_| "?".to_string(), |r| r.to_string()),
        ))
    })?;
    usize::try_from(index)
        .ok()
        .and_then(|i| set.get(i).copied())
        .ok_or_else(|| out_of_range(&index))
}

pub fn refused(refusal: StepRefused) -> PyErr {
    match refusal {
        StepRefused::NeverReset => ResetNeeded::new_err("call reset() before step()"),
        StepRefused::EpisodeOver => ResetNeeded::new_err(
            "the episode has ended (terminated or truncated); call reset() before stepping again",
        ),
    }
}

/// One environment.
#[pyclass(module = "priornav._native", name = "Env")]
pub struct SingleEnv {
    spec: Arc<Spec>,
    episodes: Episodes,
    /// Some reset was given a seed (otherwise the Python layer seeds the first).
    seeded: bool,
}

#[pymethods]
impl SingleEnv {
    #[new]
    #[pyo3(signature = (room, world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, split="train".to_string(), objects="known".to_string(), stop=false, step_limit=None, history=4, detector_noise=0.02, scenes=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        room: String,
        world: Option<String>,
        world_file: Option<std::path::PathBuf>,
        world_seed: u64,
        split: String,
        objects: String,
        stop: bool,
        step_limit: Option<u32>,
        history: usize,
        detector_noise: f32,
        scenes: Option<std::path::PathBuf>,
    ) -> PyResult<SingleEnv> {
        guard(|| {
            let args = SpecArgs {
                room,
                world,
                world_file,
                world_seed,
                split,
                objects,
                stop,
                step_limit,
                history,
                detector_noise,
                scenes,
            };
            let spec = py.detach(|| Spec::new(args))?;
            let sampler = py.detach(|| spec.sampler())?;
            Ok(SingleEnv {
                episodes: Episodes::new(&spec, sampler, 0),
                spec: Arc::new(spec),
                seeded: false,
            })
        })
    }

    /// Starts an episode; see `PriorNavEnv.reset`. `options` may hold `scene`
    /// (index), `target` (category name) and `start` (`(x, y, heading)`).
    #[pyo3(signature = (seed=None, options=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
        options: Option<Bound<'py, PyDict>>,
    ) -> PyResult<(Bound<'py, PyDict>, Bound<'py, PyDict>)> {
        guard(|| {
            self.seeded |= seed.is_some();
            match options.as_ref().filter(|o| !o.is_empty()) {
                None => self.episodes.reset(&self.spec, seed).map_err(internal)?,
                Some(options) => self.reset_with_options(seed, options)?,
            }
            let obs = observation(py, &self.spec, &mut self.episodes)?;
            Ok((obs, info(py, &self.episodes, false, None)?))
        })
    }

    /// `(observation, reward, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            let action = parse_action(action, self.spec.env.with_stop)?;
            let Transition {
                reward,
                terminated,
                truncated,
                success,
                spl,
            } = self.episodes.step(action).map_err(refused)?;
            let obs = observation(py, &self.spec, &mut self.episodes)?;
            let info = info(py, &self.episodes, success, spl)?;
            (obs, reward, terminated, truncated, info).into_pyobject(py)
        })
    }

    /// The top-down picture of the current state, `[height, width, 3]` uint8: the
    /// room, the agent and its field of view (the success distance), the path so far
    /// and the target's instances ringed.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        guard(|| picture(py, &self.spec, &self.episodes))
    }

    /// Whether a reset has been given a seed.
    #[getter]
    fn seeded(&self) -> bool {
        self.seeded
    }

    /// The benchmark indices of the scenes episodes are drawn from.
    #[getter]
    fn scene_indices(&self) -> Vec<u32> {
        self.episodes
            .sampler()
            .worlds()
            .iter()
            .map(|w| w.scene().index)
            .collect()
    }

    /// The agent's pose `(x, y, heading)`, None before the first reset.
    #[getter]
    fn pose(&self) -> Option<(u16, u16, u8)> {
        self.episodes
            .env()
            .pose()
            .map(|p| (p.cell.x, p.cell.y, p.heading))
    }

    /// Whether an episode is running (reset, and not yet terminated or truncated).
    #[getter]
    fn running(&self) -> bool {
        self.episodes.is_running()
    }
}

impl SingleEnv {
    fn reset_with_options(
        &mut self,
        seed: Option<u64>,
        options: &Bound<'_, PyDict>,
    ) -> PyResult<()> {
        let mut scene = None;
        let mut target = None;
        let mut start = None;
        for (key, value) in options.iter() {
            match key.extract::<String>()?.as_str() {
                "scene" => {
                    scene = Some(value.extract::<u32>().map_err(|_| {
                        value_error(format!(
                            "options['scene'] must be a scene index, got {value}"
                        ))
                    })?)
                }
                "target" => {
                    target = Some(value.extract::<String>().map_err(|_| {
                        value_error(format!(
                            "options['target'] must be a category name, got {value}"
                        ))
                    })?)
                }
                "start" => {
                    start = Some(value.extract::<(u16, u16, u8)>().map_err(|_| {
                        value_error(format!(
                            "options['start'] must be (x, y, heading), got {value}"
                        ))
                    })?)
                }
                other => {
                    return Err(value_error(format!(
                        "unknown reset option {other:?}; valid options: scene, target, start"
                    )));
                }
            }
        }
        let (Some(scene), Some(target)) = (scene, target) else {
            return Err(value_error(
                "reset options name an episode: give both 'scene' (an index) and 'target' (a category name), and optionally 'start' ((x, y, heading))",
            ));
        };
        let sampler = self.episodes.sampler();
        let Some(position) = sampler
            .worlds()
            .iter()
            .position(|w| w.scene().index == scene)
        else {
            return Err(value_error(format!(
                "scene {scene} is not among this environment's scenes {:?}",
                self.scene_indices()
            )));
        };
        let class = Class::from_name(&target)
            .filter(|c| sampler.targets(position).contains(c))
            .ok_or_else(|| {
                let valid: Vec<&str> = sampler.targets(position).iter().map(|c| c.name()).collect();
                value_error(format!(
                    "{target:?} is not a target of this environment's object split in scene {scene}; valid targets there: {}",
                    valid.join(", ")
                ))
            })?;
        let world = Arc::clone(&sampler.worlds()[position]);
        let pose = start.map(|(x, y, heading)| (Cell { x, y }, heading));
        self.episodes
            .reset_to(&self.spec, seed, world, class, pose)
            .map_err(invalid)
    }
}
