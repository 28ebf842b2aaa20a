//! The evaluation protocol from Python: `eval_episodes` returns the fixed episode
//! list `learner eval` runs for a (room, setting), and `evaluate` runs a Python policy
//! on the reported settings exactly as `learner eval` runs a network (same episodes,
//! same per-episode action and noise seeds, actions sampled from the policy's
//! softmax with `learning::sampling::sample_action`), returning eval.json's format.

use crate::errors::{guard, internal, invalid, value_error};
use crate::spec::{compiled_split, parse_room, parse_world};
use learning::sampling::sample_action;
use numpy::{
    PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyArrayMethods, PyUntypedArrayMethods,
};
use pyo3::intern;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use sim::RoomType;
use sim::action::Action;
use sim::env::{Env, EnvConfig, ObservationLayout};
use sim::metrics::EpisodeRecord;
use sim::protocol::{EpisodeSpec, EvalSetting, draw_episode_specs, episode_seeds};
use sim::scene_library::{SceneLibrary, SceneSource};
use sim::world::{World, WorldConfig};
use std::sync::Arc;

/// One episode of a list as Python gets it: `(scene_index, target, x, y, heading)`.
type EpisodeTuple = (u32, &'static str, u16, u16, u8);

/// A start pose: `(x, y, heading)`.
type Start = (u16, u16, u8);

/// A setting's compiled scenes and its episode list.
type SettingEpisodes = (Arc<Vec<Arc<World>>>, Vec<EpisodeSpec>);

fn parse_setting(name: &str) -> PyResult<EvalSetting> {
    EvalSetting::parse(name).ok_or_else(|| {
        let mut valid: Vec<String> = EvalSetting::reported().iter().map(|s| s.slug()).collect();
        valid.push(EvalSetting::validation().slug());
        value_error(format!(
            "unknown setting {name:?}; valid settings: {}",
            valid.join(", ")
        ))
    })
}

fn scene_source(
    world: &WorldConfig,
    world_seed: u64,
    scenes: Option<std::path::PathBuf>,
) -> PyResult<SceneSource> {
    Ok(match scenes {
        Some(dir) => {
            SceneSource::Files(Arc::new(SceneLibrary::load(&dir, world).map_err(invalid)?))
        }
        None => SceneSource::Generated {
            world_seed,
            layout: world.layout,
        },
    })
}

/// The setting's scenes and its episode list.
fn setting_episodes(
    room: RoomType,
    setting: EvalSetting,
    source: &SceneSource,
    world: &WorldConfig,
    per_scene: usize,
    eval_seed: u64,
) -> PyResult<SettingEpisodes> {
    let worlds = compiled_split(room, setting.scenes.split(), source, world)?;
    let specs =
        draw_episode_specs(room, setting, &worlds, per_scene, eval_seed).map_err(invalid)?;
    Ok((worlds, specs))
}

/// The episode list of (`room`, `setting`): `(scene_index, target, x, y, heading)`
/// per episode, in the protocol's order.
#[pyfunction]
#[pyo3(signature = (room, setting, world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, episodes=sim::protocol::DEFAULT_EPISODES, eval_seed=sim::protocol::DEFAULT_EVAL_SEED, scenes=None))]
#[allow(clippy::too_many_arguments)]
pub fn eval_episodes(
    py: Python<'_>,
    room: String,
    setting: String,
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
    episodes: usize,
    eval_seed: u64,
    scenes: Option<std::path::PathBuf>,
) -> PyResult<Vec<EpisodeTuple>> {
    guard(|| {
        let room = parse_room(&room)?;
        let setting = parse_setting(&setting)?;
        let world = parse_world(world.as_deref(), world_file, world_seed)?;
        let source = scene_source(&world, world_seed, scenes)?;
        let (_, specs) =
            py.detach(|| setting_episodes(room, setting, &source, &world, episodes, eval_seed))?;
        Ok(specs
            .iter()
            .map(|s| {
                (
                    s.scene_index,
                    s.target.name(),
                    s.cell.x,
                    s.cell.y,
                    s.heading,
                )
            })
            .collect())
    })
}

/// One lockstep row of the evaluation.
struct Row {
    env: Env,
    rng: ChaCha8Rng,
    /// Position in the episode list; `None` once the list has run out.
    episode: Option<usize>,
    first: bool,
}

/// Runs `policy` on `settings` in `room` and returns the report as JSON text
/// (eval.json's format: `learner table` reads it).
#[pyfunction]
#[pyo3(signature = (policy, room, settings, world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, stop=false, episodes=sim::protocol::DEFAULT_EPISODES, eval_seed=sim::protocol::DEFAULT_EVAL_SEED, action_seed=sim::protocol::DEFAULT_ACTION_SEED, batch=32, method="Python".to_string(), episode_starts=false, scenes=None))]
#[allow(clippy::too_many_arguments)]
pub fn evaluate(
    py: Python<'_>,
    policy: Bound<'_, PyAny>,
    room: String,
    settings: Vec<String>,
    world: Option<String>,
    world_file: Option<std::path::PathBuf>,
    world_seed: u64,
    stop: bool,
    episodes: usize,
    eval_seed: u64,
    action_seed: u64,
    batch: usize,
    method: String,
    episode_starts: bool,
    scenes: Option<std::path::PathBuf>,
) -> PyResult<String> {
    guard(|| {
        let room = parse_room(&room)?;
        let settings = settings
            .iter()
            .map(|s| parse_setting(s))
            .collect::<PyResult<Vec<_>>>()?;
        if batch == 0 {
            return Err(value_error("batch must be at least 1, got 0"));
        }
        let world = parse_world(world.as_deref(), world_file, world_seed)?;
        let source = scene_source(&world, world_seed, scenes.clone())?;
        // The evaluation's environment: the run's action set, everything else the
        // training default (runtime::setup::env_config).
        let env_config = EnvConfig {
            with_stop: stop,
            world: world.clone(),
            ..EnvConfig::default()
        };
        let names = crate::spec::name_vectors(&world)?;
        let mut results = Vec::with_capacity(settings.len());
        for setting in settings {
            let (worlds, specs) = py
                .detach(|| setting_episodes(room, setting, &source, &world, episodes, eval_seed))?;
            let run = Run {
                room,
                setting,
                specs: &specs,
                worlds: &worlds,
                env_config: &env_config,
                names: &names,
                action_seed,
                batch,
                episode_starts,
            };
            let (records, starts) = run.execute(py, &policy)?;
            results.push(setting_result(setting, &records, &starts));
        }
        let report = json!({
            "room": room,
            "method": method,
            "seed": null,
            "with_stop": stop,
            "frames_trained": null,
            "eval_seed": eval_seed,
            "action_seed": action_seed,
            "world_seed": world_seed,
            "settings": results,
        });
        let mut report = report;
        if let (Some(dir), Some(object)) = (scenes, report.as_object_mut()) {
            object.insert(
                "scene_files".to_string(),
                json!(dir.join(sim::scene_library::MANIFEST_FILE)),
            );
        }
        serde_json::to_string(&report).map_err(internal)
    })
}

/// One setting's run.
struct Run<'a> {
    room: RoomType,
    setting: EvalSetting,
    specs: &'a [EpisodeSpec],
    worlds: &'a [Arc<World>],
    env_config: &'a EnvConfig,
    names: &'a [f32],
    action_seed: u64,
    batch: usize,
    episode_starts: bool,
}

impl Run<'_> {
    fn start(&self, episode: usize) -> PyResult<Row> {
        let spec = &self.specs[episode];
        let (actions, noise) = episode_seeds(self.action_seed, self.room, self.setting, episode);
        let world = self
            .worlds
            .iter()
            .find(|w| w.scene().index == spec.scene_index)
            .ok_or_else(|| internal(format!("scene {} not compiled", spec.scene_index)))?;
        let mut env = Env::new(self.env_config, noise);
        env.reset_at(Arc::clone(world), spec.target, spec.cell, spec.heading)
            .map_err(internal)?;
        Ok(Row {
            env,
            rng: ChaCha8Rng::seed_from_u64(actions),
            episode: Some(episode),
            first: true,
        })
    }

    /// Every episode to its end; the records and start poses in list order.
    fn execute(
        &self,
        py: Python<'_>,
        policy: &Bound<'_, PyAny>,
    ) -> PyResult<(Vec<EpisodeRecord>, Vec<Start>)> {
        let set = Action::action_set(self.env_config.with_stop);
        let layout = ObservationLayout::new(self.env_config);
        let width = self.batch.min(self.specs.len());
        let mut rows = (0..width)
            .map(|e| self.start(e))
            .collect::<PyResult<Vec<_>>>()?;
        let mut next = width;
        let mut records: Vec<Option<EpisodeRecord>> = vec![None; self.specs.len()];
        let starts = self
            .specs
            .iter()
            .map(|s| (s.cell.x, s.cell.y, s.heading))
            .collect();
        let numpy = py.import(intern!(py, "numpy"))?;
        let mut readings = vec![0.0f32; layout.scores_len];
        while rows.iter().any(|r| r.episode.is_some()) {
            let obs = self.observations(py, &mut rows, &layout, &mut readings)?;
            let output = if self.episode_starts {
                let first: Vec<bool> = rows.iter().map(|r| r.first).collect();
                policy.call1((obs, PyArray1::from_vec(py, first)))?
            } else {
                policy.call1((obs,))?
            };
            let output = numpy.call_method1(intern!(py, "asarray"), (output,))?;
            let actions = self.actions(py, &numpy, &output, &mut rows, set.len())?;
            for (row, action) in rows.iter_mut().zip(actions) {
                let Some(episode) = row.episode else { continue };
                row.first = false;
                let outcome = row.env.step(set[action]);
                if !outcome.done {
                    continue;
                }
                records[episode] = outcome.episode;
                if next < self.specs.len() {
                    *row = self.start(next)?;
                    next += 1;
                } else {
                    row.episode = None;
                }
            }
            py.check_signals()?;
        }
        let records = records
            .into_iter()
            .enumerate()
            .map(|(i, r)| r.ok_or_else(|| internal(format!("episode {i} ended without a record"))))
            .collect::<PyResult<Vec<_>>>()?;
        Ok((records, starts))
    }

    /// The batch's observations as the environments' observation dict (batched).
    fn observations<'py>(
        &self,
        py: Python<'py>,
        rows: &mut [Row],
        layout: &ObservationLayout,
        readings: &mut [f32],
    ) -> PyResult<Bound<'py, PyDict>> {
        let b = rows.len();
        let c = layout.num_detectors;
        let d = self.names.len() / sim::catalog::NUM_CATEGORIES;
        let visual = PyArray3::<f32>::zeros(py, [b, layout.history, layout.frame_len], false);
        let scores = PyArray2::<f32>::zeros(py, [b, c], false);
        let geometry = PyArray3::<f32>::zeros(py, [b, 3, c], false);
        let target = PyArray1::<i64>::zeros(py, [b], false);
        let target_vector = PyArray2::<f32>::zeros(py, [b, d], false);
        {
            // SAFETY: the arrays are new, contiguous and not yet shared.
            let (v, s, g, t, w) = unsafe {
                (
                    visual.as_slice_mut().map_err(internal)?,
                    scores.as_slice_mut().map_err(internal)?,
                    geometry.as_slice_mut().map_err(internal)?,
                    target.as_slice_mut().map_err(internal)?,
                    target_vector.as_slice_mut().map_err(internal)?,
                )
            };
            let vl = layout.visual_len;
            for (i, row) in rows.iter().enumerate() {
                row.env
                    .write_observation(&mut v[i * vl..(i + 1) * vl], readings);
                s[i * c..(i + 1) * c].copy_from_slice(&readings[..c]);
                g[i * 3 * c..(i + 1) * 3 * c].copy_from_slice(&readings[c..]);
                let class = row.env.target().index();
                t[i] = class as i64;
                w[i * d..(i + 1) * d].copy_from_slice(&self.names[class * d..(class + 1) * d]);
            }
        }
        let obs = PyDict::new(py);
        obs.set_item(intern!(py, "visual"), visual)?;
        obs.set_item(intern!(py, "scores"), scores)?;
        obs.set_item(intern!(py, "detector_geometry"), geometry)?;
        obs.set_item(intern!(py, "target"), target)?;
        obs.set_item(intern!(py, "target_vector"), target_vector)?;
        Ok(obs)
    }

    /// An action index per row from the policy's output: logits `[B, A]` (floats,
    /// sampled with each episode's RNG) or actions `[B]` (integers).
    fn actions(
        &self,
        py: Python<'_>,
        numpy: &Bound<'_, PyModule>,
        output: &Bound<'_, PyAny>,
        rows: &mut [Row],
        num_actions: usize,
    ) -> PyResult<Vec<usize>> {
        let b = rows.len();
        let array = output.cast::<numpy::PyUntypedArray>().map_err(internal)?;
        let kind = array.dtype().kind();
        let shape = array.shape().to_vec();
        let mut actions = vec![0usize; b];
        match kind {
            b'f' => {
                if shape != [b, num_actions] {
                    return Err(value_error(format!(
                        "the policy returned logits of shape {shape:?}; expected ({b}, {num_actions}) for a batch of {b}"
                    )));
                }
                let logits = numpy.call_method1(
                    intern!(py, "ascontiguousarray"),
                    (output, intern!(py, "float32")),
                )?;
                let logits = logits.cast::<PyArray2<f32>>().map_err(internal)?.readonly();
                let logits = logits.as_slice().map_err(internal)?;
                for (i, row) in rows.iter_mut().enumerate() {
                    if row.episode.is_none() {
                        continue;
                    }
                    let row_logits = &logits[i * num_actions..(i + 1) * num_actions];
                    if row_logits.iter().any(|l| !l.is_finite()) {
                        return Err(value_error(format!(
                            "the policy's logits for batch row {i} are not all finite: {row_logits:?}"
                        )));
                    }
                    actions[i] = sample_action(row_logits, &mut row.rng).0;
                }
            }
            b'i' | b'u' => {
                if shape != [b] {
                    return Err(value_error(format!(
                        "the policy returned integer actions of shape {shape:?}; expected ({b},) for a batch of {b}"
                    )));
                }
                let chosen = numpy.call_method1(
                    intern!(py, "ascontiguousarray"),
                    (output, intern!(py, "int64")),
                )?;
                let chosen = chosen.cast::<PyArray1<i64>>().map_err(internal)?.readonly();
                for (i, (&a, row)) in chosen
                    .as_slice()
                    .map_err(internal)?
                    .iter()
                    .zip(rows.iter())
                    .enumerate()
                {
                    if row.episode.is_none() {
                        continue;
                    }
                    actions[i] = usize::try_from(a).ok().filter(|&a| a < num_actions).ok_or_else(|| {
                        value_error(format!(
                            "the policy chose action {a} for batch row {i}; the action set has {num_actions} actions"
                        ))
                    })?;
                }
            }
            _ => {
                return Err(value_error(format!(
                    "the policy must return float logits of shape ({b}, {num_actions}) or integer actions of shape ({b},); got an array of dtype kind {:?} and shape {shape:?}",
                    kind as char
                )));
            }
        }
        Ok(actions)
    }
}

/// One setting's entry of eval.json: the metrics, then the records as columns (with
/// the start poses), as `learner eval` writes them.
fn setting_result(
    setting: EvalSetting,
    records: &[EpisodeRecord],
    starts: &[Start],
) -> serde_json::Value {
    let n = records.len();
    let mean = |f: fn(&EpisodeRecord) -> u32| {
        if n == 0 {
            0.0
        } else {
            records.iter().map(|r| f64::from(f(r))).sum::<f64>() / n as f64
        }
    };
    json!({
        "setting": setting,
        "episodes": n,
        "success_rate": sim::metrics::success_rate(records),
        "spl": sim::metrics::spl(records),
        "mean_length": mean(|r| r.actions),
        "mean_shortest": mean(|r| r.shortest),
        "records": {
            "success": records.iter().map(|r| if r.success { '1' } else { '0' }).collect::<String>(),
            "actions": records.iter().map(|r| r.actions).collect::<Vec<_>>(),
            "shortest": records.iter().map(|r| r.shortest).collect::<Vec<_>>(),
            "target": records.iter().map(|r| r.target).collect::<Vec<_>>(),
            "scene_index": records.iter().map(|r| r.scene_index).collect::<Vec<_>>(),
            "start_x": starts.iter().map(|s| s.0).collect::<Vec<_>>(),
            "start_y": starts.iter().map(|s| s.1).collect::<Vec<_>>(),
            "start_heading": starts.iter().map(|s| char::from(b'0' + s.2)).collect::<String>(),
        },
    })
}
