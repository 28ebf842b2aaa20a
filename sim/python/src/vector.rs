//! `_native.VecEnv`: N environments stepped in one call for
//! `priornav.PriorNavVectorEnv`. The call checks every action, releases the GIL and
//! steps all sub-environments (on a thread pool of its own when asked for more
//! than one thread), each writing its row of the output arrays in place: no Python
//! object is made per sub-environment per step.
//!
//! Autoreset follows Gymnasium 1.x's modes exactly as `gymnasium.vector.SyncVectorEnv`
//! runs them over single environments (the tests compare the two step for step):
//! - next-step: a sub-environment that ended is reset by the next step, whose action
//!   it ignores (reward 0, not terminated, not truncated, the reset's info);
//! - same-step: it is reset in the step that ends it; the ended episode's last
//!   observation and info go to the `final_*` rows;
//! - disabled: it stays ended until `reset` with a mask resets it.

use crate::episode::{EpisodeInfo, Episodes, StepRefused, Transition};
use crate::errors::{ResetNeeded, guard, internal, value_error};
use crate::single::refused;
use crate::spec::{Spec, SpecArgs};
use numpy::{Element, PyArray1, PyArray2, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use sim::action::Action;
use std::sync::Arc;

/// Gymnasium's `AutoresetMode`, by its value.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Autoreset {
    NextStep,
    SameStep,
    Disabled,
}

impl Autoreset {
    fn parse(name: &str) -> PyResult<Autoreset> {
        match name {
            "NextStep" => Ok(Autoreset::NextStep),
            "SameStep" => Ok(Autoreset::SameStep),
            "Disabled" => Ok(Autoreset::Disabled),
            _ => Err(crate::errors::unknown_name(
                "autoreset mode",
                name,
                &["NextStep", "SameStep", "Disabled"],
            )),
        }
    }
}

/// One sub-environment.
struct Slot {
    episodes: Episodes,
    /// Next-step mode: the last step ended the episode, the next one resets it.
    reset_pending: bool,
}

/// One row per sub-environment of an observation batch.
struct ObsRows<'a> {
    /// `[N][history * frame_len]`
    visual: &'a mut [f32],
    /// `[N][C]`
    scores: &'a mut [f32],
    /// `[N][3C]`
    geometry: &'a mut [f32],
    /// `[N]`
    target: &'a mut [i64],
    /// `[N][D]`
    target_vector: &'a mut [f32],
}

/// One row per sub-environment of the info arrays.
struct InfoRows<'a> {
    success: &'a mut [bool],
    scene_index: &'a mut [i64],
    target: &'a mut [i64],
    shortest: &'a mut [i64],
    steps: &'a mut [i64],
    spl: &'a mut [f64],
}

/// Everything one step or reset writes, one row per sub-environment.
struct Rows<'a> {
    obs: ObsRows<'a>,
    reward: &'a mut [f64],
    terminated: &'a mut [bool],
    truncated: &'a mut [bool],
    info: InfoRows<'a>,
    /// The row's transition ended an episode (next-step and disabled: the SPL is in
    /// `info.spl`; same-step: the ended episode is in the `final_*` rows).
    ended: &'a mut [bool],
    final_obs: ObsRows<'a>,
    final_info: InfoRows<'a>,
}

fn split<T>(slice: &mut [T], rows: usize, total: usize) -> (&mut [T], &mut [T]) {
    let stride = slice.len() / total.max(1);
    slice.split_at_mut(rows * stride)
}

impl<'a> ObsRows<'a> {
    fn split_at(self, rows: usize, total: usize) -> (ObsRows<'a>, ObsRows<'a>) {
        let (va, vb) = split(self.visual, rows, total);
        let (sa, sb) = split(self.scores, rows, total);
        let (ga, gb) = split(self.geometry, rows, total);
        let (ta, tb) = split(self.target, rows, total);
        let (wa, wb) = split(self.target_vector, rows, total);
        (
            ObsRows {
                visual: va,
                scores: sa,
                geometry: ga,
                target: ta,
                target_vector: wa,
            },
            ObsRows {
                visual: vb,
                scores: sb,
                geometry: gb,
                target: tb,
                target_vector: wb,
            },
        )
    }

    /// Writes row `row` from `episodes`.
    fn write(&mut self, row: usize, spec: &Spec, episodes: &mut Episodes) {
        let l = spec.layout;
        let (v, c, d) = (l.visual_len, l.num_detectors, spec.word_dim);
        self.target[row] = i64::from(episodes.write_observation(
            spec,
            &mut self.visual[row * v..(row + 1) * v],
            &mut self.scores[row * c..(row + 1) * c],
            &mut self.geometry[row * 3 * c..(row + 1) * 3 * c],
            &mut self.target_vector[row * d..(row + 1) * d],
        ));
    }
}

impl<'a> InfoRows<'a> {
    fn split_at(self, rows: usize, total: usize) -> (InfoRows<'a>, InfoRows<'a>) {
        let (a0, b0) = split(self.success, rows, total);
        let (a1, b1) = split(self.scene_index, rows, total);
        let (a2, b2) = split(self.target, rows, total);
        let (a3, b3) = split(self.shortest, rows, total);
        let (a4, b4) = split(self.steps, rows, total);
        let (a5, b5) = split(self.spl, rows, total);
        (
            InfoRows {
                success: a0,
                scene_index: a1,
                target: a2,
                shortest: a3,
                steps: a4,
                spl: a5,
            },
            InfoRows {
                success: b0,
                scene_index: b1,
                target: b2,
                shortest: b3,
                steps: b4,
                spl: b5,
            },
        )
    }

    /// Zeros row `row` (a row whose sub-environment has no info this call).
    fn clear(&mut self, row: usize) {
        self.write(row, EpisodeInfo::default(), false, None);
        self.target[row] = 0;
    }

    fn write(&mut self, row: usize, facts: EpisodeInfo, success: bool, spl: Option<f64>) {
        self.success[row] = success;
        self.scene_index[row] = i64::from(facts.scene_index);
        self.target[row] = facts.target.index() as i64;
        self.shortest[row] = i64::from(facts.shortest);
        self.steps[row] = i64::from(facts.steps);
        self.spl[row] = spl.unwrap_or(0.0);
    }
}

impl<'a> Rows<'a> {
    fn split_at(self, rows: usize, total: usize) -> (Rows<'a>, Rows<'a>) {
        let (oa, ob) = self.obs.split_at(rows, total);
        let (ra, rb) = split(self.reward, rows, total);
        let (ta, tb) = split(self.terminated, rows, total);
        let (ua, ub) = split(self.truncated, rows, total);
        let (ia, ib) = self.info.split_at(rows, total);
        let (ea, eb) = split(self.ended, rows, total);
        let (fa, fb) = self.final_obs.split_at(rows, total);
        let (ga, gb) = self.final_info.split_at(rows, total);
        (
            Rows {
                obs: oa,
                reward: ra,
                terminated: ta,
                truncated: ua,
                info: ia,
                ended: ea,
                final_obs: fa,
                final_info: ga,
            },
            Rows {
                obs: ob,
                reward: rb,
                terminated: tb,
                truncated: ub,
                info: ib,
                ended: eb,
                final_obs: fb,
                final_info: gb,
            },
        )
    }

    /// Row `row` after a reset of its sub-environment.
    fn write_reset(&mut self, row: usize, spec: &Spec, episodes: &mut Episodes) {
        self.obs.write(row, spec, episodes);
        self.reward[row] = 0.0;
        self.terminated[row] = false;
        self.truncated[row] = false;
        self.info.write(row, episodes.info(), false, None);
        self.ended[row] = false;
    }

    fn write_transition(&mut self, row: usize, t: &Transition) {
        self.reward[row] = t.reward;
        self.terminated[row] = t.terminated;
        self.truncated[row] = t.truncated;
        self.ended[row] = t.terminated || t.truncated;
    }
}

/// What a batch of rows is asked to do.
#[derive(Copy, Clone)]
enum Work<'a> {
    Step {
        actions: &'a [Action],
        mode: Autoreset,
    },
    /// Reset the rows whose mask is set (each with its seed); the others only
    /// rewrite their current observation.
    Reset {
        seeds: &'a [Option<u64>],
        mask: &'a [bool],
    },
}

/// Runs `work` on `slots` (rows `first..first + slots.len()` of the batch) writing
/// `rows`, splitting the rows between the pool's threads; returns whether any row's
/// step ended an episode.
fn run(
    spec: &Spec,
    slots: &mut [Slot],
    mut rows: Rows<'_>,
    work: Work<'_>,
    first: usize,
    grain: usize,
) -> Result<bool, String> {
    if slots.len() > grain {
        let mid = slots.len() / 2;
        let total = slots.len();
        let (left, right) = slots.split_at_mut(mid);
        let (rows_left, rows_right) = rows.split_at(mid, total);
        let (a, b) = rayon::join(
            || run(spec, left, rows_left, work, first, grain),
            || run(spec, right, rows_right, work, first + mid, grain),
        );
        return Ok(a? | b?);
    }
    let mut any_ended = false;
    for (row, slot) in slots.iter_mut().enumerate() {
        let index = first + row;
        match work {
            Work::Reset { seeds, mask } => {
                if mask[index] {
                    slot.episodes
                        .reset(spec, seeds[index])
                        .map_err(|e| e.to_string())?;
                    slot.reset_pending = false;
                    rows.write_reset(row, spec, &mut slot.episodes);
                } else {
                    rows.obs.write(row, spec, &mut slot.episodes);
                    rows.info.clear(row);
                }
            }
            Work::Step { actions, mode } => {
                if mode == Autoreset::NextStep && slot.reset_pending {
                    slot.episodes.reset(spec, None).map_err(|e| e.to_string())?;
                    slot.reset_pending = false;
                    rows.write_reset(row, spec, &mut slot.episodes);
                    continue;
                }
                // Refusals were ruled out before any row was stepped.
                let t = slot
                    .episodes
                    .step(actions[index])
                    .map_err(|e| format!("{e:?}"))?;
                rows.write_transition(row, &t);
                let ended = t.terminated || t.truncated;
                any_ended |= ended;
                if mode == Autoreset::SameStep && ended {
                    rows.final_obs.write(row, spec, &mut slot.episodes);
                    rows.final_info
                        .write(row, slot.episodes.info(), t.success, t.spl);
                    slot.episodes.reset(spec, None).map_err(|e| e.to_string())?;
                    rows.obs.write(row, spec, &mut slot.episodes);
                    rows.info.write(row, slot.episodes.info(), false, None);
                } else {
                    rows.obs.write(row, spec, &mut slot.episodes);
                    rows.info.write(row, slot.episodes.info(), t.success, t.spl);
                    slot.reset_pending = mode == Autoreset::NextStep && ended;
                }
            }
        }
    }
    Ok(any_ended)
}

/// The output arrays of one call, `N` rows each.
struct Arrays {
    visual: Py<PyArray3<f32>>,
    scores: Py<PyArray2<f32>>,
    geometry: Py<PyArray3<f32>>,
    target: Py<PyArray1<i64>>,
    target_vector: Py<PyArray2<f32>>,
    reward: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    info: [Py<PyAny>; 6],
    ended: Py<PyArray1<bool>>,
}

fn zeros1<T: Element>(py: Python<'_>, n: usize) -> Py<PyArray1<T>> {
    PyArray1::<T>::zeros(py, [n], false).unbind()
}

impl Arrays {
    /// Zeroed arrays.
    fn new(py: Python<'_>, spec: &Spec, n: usize) -> Arrays {
        let l = spec.layout;
        let c = l.num_detectors;
        Arrays {
            visual: PyArray3::zeros(py, [n, l.history, l.frame_len], false).unbind(),
            scores: PyArray2::zeros(py, [n, c], false).unbind(),
            geometry: PyArray3::zeros(py, [n, 3, c], false).unbind(),
            target: zeros1(py, n),
            target_vector: PyArray2::zeros(py, [n, spec.word_dim], false).unbind(),
            reward: zeros1(py, n),
            terminated: zeros1(py, n),
            truncated: zeros1(py, n),
            info: [
                zeros1::<bool>(py, n).into_any(),
                zeros1::<i64>(py, n).into_any(),
                zeros1::<i64>(py, n).into_any(),
                zeros1::<i64>(py, n).into_any(),
                zeros1::<i64>(py, n).into_any(),
                zeros1::<f64>(py, n).into_any(),
            ],
            ended: zeros1(py, n),
        }
    }

    /// Arrays for a step, which writes every element of every row: the numeric ones
    /// left uninitialised until then (a step's observation is ~70 KB per 16 rows, and
    /// fresh zeroed pages would cost page faults every step), the flags zeroed (a
    /// `bool` must never hold another byte, even before it is written).
    fn uninit(py: Python<'_>, spec: &Spec, n: usize) -> Arrays {
        fn u1<T: Element>(py: Python<'_>, n: usize) -> Py<PyArray1<T>> {
            // SAFETY: every element is written before Python reads the array.
            unsafe { PyArray1::<T>::new(py, [n], false) }.unbind()
        }
        let l = spec.layout;
        let c = l.num_detectors;
        // SAFETY (each `new`): as in `u1`.
        unsafe {
            Arrays {
                visual: PyArray3::new(py, [n, l.history, l.frame_len], false).unbind(),
                scores: PyArray2::new(py, [n, c], false).unbind(),
                geometry: PyArray3::new(py, [n, 3, c], false).unbind(),
                target: u1(py, n),
                target_vector: PyArray2::new(py, [n, spec.word_dim], false).unbind(),
                reward: u1(py, n),
                terminated: zeros1(py, n),
                truncated: zeros1(py, n),
                info: [
                    zeros1::<bool>(py, n).into_any(),
                    u1::<i64>(py, n).into_any(),
                    u1::<i64>(py, n).into_any(),
                    u1::<i64>(py, n).into_any(),
                    u1::<i64>(py, n).into_any(),
                    u1::<f64>(py, n).into_any(),
                ],
                ended: zeros1(py, n),
            }
        }
    }

    /// `(visual, scores, geometry, target, target_vector)` as a tuple.
    fn obs_tuple<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        (
            self.visual.clone_ref(py),
            self.scores.clone_ref(py),
            self.geometry.clone_ref(py),
            self.target.clone_ref(py),
            self.target_vector.clone_ref(py),
        )
            .into_pyobject(py)
    }

    /// `(success, scene_index, target, shortest_path_length, steps, spl)`.
    fn info_tuple<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
        PyTuple::new(py, self.info.iter().map(|a| a.clone_ref(py)))
    }
}

/// Mutable slices of the arrays of `a`, for one call with the GIL released.
///
/// SAFETY: the arrays are C-contiguous and owned by the vector environment (fresh
/// ones per call, or its own when `copy=False`, which the documentation says the
/// next call overwrites); nothing else writes them while the call runs.
unsafe fn slices<'a>(py: Python<'_>, a: &'a Arrays, f: &'a Arrays) -> PyResult<Rows<'a>> {
    // An array's data as a slice for the call's life (the lint's concern, a `&mut`
    // from a `&`, is this function's contract: see `slices`).
    #[allow(clippy::mut_from_ref)]
    fn s<'a, T: Element, D: numpy::ndarray::Dimension>(
        py: Python<'_>,
        array: &'a Py<numpy::PyArray<T, D>>,
    ) -> PyResult<&'a mut [T]> {
        let bound = array.bind(py);
        // SAFETY: see `slices`; the slice lives as long as the `Py` handle.
        let slice = unsafe { bound.as_slice_mut() }.map_err(internal)?;
        Ok(unsafe { std::slice::from_raw_parts_mut(slice.as_mut_ptr(), slice.len()) })
    }
    #[allow(clippy::mut_from_ref)]
    fn i<'a, T: Element>(py: Python<'_>, array: &'a Py<PyAny>) -> PyResult<&'a mut [T]> {
        let bound = array.bind(py).cast::<PyArray1<T>>().map_err(internal)?;
        let slice = unsafe { bound.as_slice_mut() }.map_err(internal)?;
        Ok(unsafe { std::slice::from_raw_parts_mut(slice.as_mut_ptr(), slice.len()) })
    }
    let obs = |x: &'a Arrays| -> PyResult<ObsRows<'a>> {
        Ok(ObsRows {
            visual: s(py, &x.visual)?,
            scores: s(py, &x.scores)?,
            geometry: s(py, &x.geometry)?,
            target: s(py, &x.target)?,
            target_vector: s(py, &x.target_vector)?,
        })
    };
    let info = |x: &'a Arrays| -> PyResult<InfoRows<'a>> {
        Ok(InfoRows {
            success: i(py, &x.info[0])?,
            scene_index: i(py, &x.info[1])?,
            target: i(py, &x.info[2])?,
            shortest: i(py, &x.info[3])?,
            steps: i(py, &x.info[4])?,
            spl: i(py, &x.info[5])?,
        })
    };
    Ok(Rows {
        obs: obs(a)?,
        reward: s(py, &a.reward)?,
        terminated: s(py, &a.terminated)?,
        truncated: s(py, &a.truncated)?,
        info: info(a)?,
        ended: s(py, &a.ended)?,
        final_obs: obs(f)?,
        final_info: info(f)?,
    })
}

/// N environments in lockstep.
#[pyclass(module = "priornav._native", name = "VecEnv")]
pub struct VecEnv {
    spec: Arc<Spec>,
    slots: Vec<Slot>,
    mode: Autoreset,
    /// Fresh output arrays per call (else `own` is rewritten every call).
    copy: bool,
    own: Arrays,
    /// The same-step mode's ended episodes (always rewritten in place).
    finals: Arrays,
    pool: Option<rayon::ThreadPool>,
    /// Rows per task on the pool.
    grain: usize,
    actions: Vec<Action>,
}

#[pymethods]
impl VecEnv {
    #[new]
    #[pyo3(signature = (num_envs, room, world=None, world_file=None, world_seed=sim::generator::DEFAULT_WORLD_SEED, split="train".to_string(), objects="known".to_string(), stop=false, step_limit=None, history=4, detector_noise=0.02, scenes=None, autoreset_mode="NextStep".to_string(), num_threads=1, copy=true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        num_envs: usize,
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
        autoreset_mode: String,
        num_threads: usize,
        copy: bool,
    ) -> PyResult<VecEnv> {
        guard(|| {
            if num_envs == 0 {
                return Err(value_error("num_envs must be at least 1, got 0"));
            }
            if !(1..=1024).contains(&num_threads) {
                return Err(value_error(format!(
                    "num_threads must be in 1..=1024, got {num_threads}"
                )));
            }
            let mode = Autoreset::parse(&autoreset_mode)?;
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
            let mut slots = Vec::with_capacity(num_envs);
            for i in 0..num_envs {
                slots.push(Slot {
                    episodes: Episodes::new(&spec, spec.sampler()?, i as u64),
                    reset_pending: false,
                });
            }
            let pool = if num_threads > 1 {
                Some(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(num_threads)
                        .thread_name(|i| format!("priornav-vec-{i}"))
                        .build()
                        .map_err(internal)?,
                )
            } else {
                None
            };
            Ok(VecEnv {
                own: Arrays::new(py, &spec, num_envs),
                finals: Arrays::new(py, &spec, num_envs),
                grain: num_envs.div_ceil(num_threads * 4).max(1),
                spec: Arc::new(spec),
                slots,
                mode,
                copy,
                pool,
                actions: vec![Action::MoveAhead; num_envs],
            })
        })
    }

    /// Resets the rows of `mask` (all when None), row i with `seeds[i]`; returns
    /// `(obs tuple, info tuple)`.
    #[pyo3(signature = (seeds, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<Option<u64>>,
        mask: Option<Vec<bool>>,
    ) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyTuple>)> {
        guard(|| {
            let n = self.slots.len();
            if seeds.len() != n {
                return Err(value_error(format!(
                    "{} seeds for {n} sub-environments",
                    seeds.len()
                )));
            }
            let mask = mask.unwrap_or_else(|| vec![true; n]);
            if mask.len() != n {
                return Err(value_error(format!(
                    "reset mask of {} entries for {n} sub-environments",
                    mask.len()
                )));
            }
            let unstarted: Vec<usize> = (0..n)
                .filter(|&i| !mask[i] && !self.slots[i].episodes.started())
                .collect();
            if !unstarted.is_empty() {
                return Err(ResetNeeded::new_err(format!(
                    "sub-environments {unstarted:?} were never reset; the first reset must reset all of them"
                )));
            }
            let (arrays, _) = self.call(
                py,
                Work::Reset {
                    seeds: &seeds,
                    mask: &mask,
                },
            )?;
            Ok((arrays.obs_tuple(py)?, arrays.info_tuple(py)?))
        })
    }

    /// Steps every sub-environment with `actions` (`int64`, one per row); returns
    /// `(obs tuple, reward, terminated, truncated, info tuple, ended, any ended)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        guard(|| {
            match actions.as_slice() {
                Ok(contiguous) => self.take_actions(contiguous)?,
                Err(_) => self.take_actions(&actions.as_array().to_vec())?,
            }
            self.check_running(py)?;
            let mode = self.mode;
            let actions = std::mem::take(&mut self.actions);
            let result = self.call(
                py,
                Work::Step {
                    actions: &actions,
                    mode,
                },
            );
            self.actions = actions;
            let (arrays, any_ended) = result?;
            (
                arrays.obs_tuple(py)?,
                arrays.reward.clone_ref(py),
                arrays.terminated.clone_ref(py),
                arrays.truncated.clone_ref(py),
                arrays.info_tuple(py)?,
                arrays.ended.clone_ref(py),
                any_ended,
            )
                .into_pyobject(py)
        })
    }

    /// Steps once per row of `actions` (`[K, N]`) in this one call, into the
    /// environment's own arrays, and returns the seconds it took: a step's Rust side
    /// without Python between steps, the bench's reference for what the Python layer
    /// adds (`sim/python/bench.py`).
    fn step_many(
        &mut self,
        py: Python<'_>,
        actions: numpy::PyReadonlyArray2<'_, i64>,
    ) -> PyResult<f64> {
        guard(|| {
            let actions = actions.as_array();
            let start = std::time::Instant::now();
            for row in actions.rows() {
                let row: Vec<i64> = row.iter().copied().collect();
                self.take_actions(&row)?;
                self.check_running(py)?;
                let taken = std::mem::take(&mut self.actions);
                let copy = std::mem::replace(&mut self.copy, false);
                let result = self.call(
                    py,
                    Work::Step {
                        actions: &taken,
                        mode: self.mode,
                    },
                );
                self.copy = copy;
                self.actions = taken;
                result?;
            }
            Ok(start.elapsed().as_secs_f64())
        })
    }

    /// The same-step mode's ended episodes: `(obs tuple, info tuple)`, the rows of
    /// the sub-environments whose last step ended an episode (others hold stale data).
    fn finals<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyTuple>)> {
        Ok((self.finals.obs_tuple(py)?, self.finals.info_tuple(py)?))
    }

    /// The top-down picture of sub-environment `index` (see `Env.render`).
    fn render<'py>(
        &self,
        py: Python<'py>,
        index: usize,
    ) -> PyResult<Bound<'py, numpy::PyArray3<u8>>> {
        guard(|| {
            let slot = self.slots.get(index).ok_or_else(|| {
                value_error(format!(
                    "sub-environment {index} does not exist (num_envs = {})",
                    self.slots.len()
                ))
            })?;
            crate::single::picture(py, &self.spec, &slot.episodes)
        })
    }

    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    #[getter]
    fn num_threads(&self) -> usize {
        self.pool
            .as_ref()
            .map_or(1, rayon::ThreadPool::current_num_threads)
    }
}

impl VecEnv {
    /// Checks `actions` (one per sub-environment) against the action set into
    /// `self.actions`.
    fn take_actions(&mut self, actions: &[i64]) -> PyResult<()> {
        let n = self.slots.len();
        if actions.len() != n {
            return Err(value_error(format!(
                "actions must have shape ({n},), got ({},)",
                actions.len()
            )));
        }
        let set = Action::action_set(self.spec.env.with_stop);
        for (i, &a) in actions.iter().enumerate() {
            self.actions[i] = usize::try_from(a)
                .ok()
                .and_then(|a| set.get(a).copied())
                .ok_or_else(|| {
                    value_error(format!(
                        "actions[{i}] = {a} is out of range: the action space is Discrete({})",
                        set.len()
                    ))
                })?;
        }
        Ok(())
    }

    /// `ResetNeeded` naming the sub-environments a step would find with no running
    /// episode (none is stepped then).
    fn check_running(&self, py: Python<'_>) -> PyResult<()> {
        let refusals: Vec<(usize, StepRefused)> = self
            .slots
            .iter()
            .enumerate()
            .filter(|(_, s)| !(self.mode == Autoreset::NextStep && s.reset_pending))
            .filter_map(|(i, s)| {
                if !s.episodes.started() {
                    Some((i, StepRefused::NeverReset))
                } else if !s.episodes.is_running() {
                    Some((i, StepRefused::EpisodeOver))
                } else {
                    None
                }
            })
            .collect();
        match refusals.first() {
            None => Ok(()),
            Some(&(_, first)) => {
                let rows: Vec<usize> = refusals.iter().map(|(i, _)| *i).collect();
                Err(ResetNeeded::new_err(format!(
                    "sub-environments {rows:?}: {}",
                    refused(first).value(py)
                )))
            }
        }
    }

    /// Runs `work` over every row with the GIL released, into fresh arrays (or the
    /// environment's own when `copy` is off).
    fn call(&mut self, py: Python<'_>, work: Work<'_>) -> PyResult<(Arrays, bool)> {
        let n = self.slots.len();
        let arrays = if !self.copy {
            self.own.clone_ref(py)
        } else if matches!(work, Work::Step { .. }) {
            Arrays::uninit(py, &self.spec, n)
        } else {
            Arrays::new(py, &self.spec, n)
        };

        // SAFETY: see `slices`.
        let rows = unsafe { slices(py, &arrays, &self.finals)? };
        let spec = Arc::clone(&self.spec);
        let slots = &mut self.slots;
        let grain = self.grain;
        let pool = self.pool.as_ref();
        let outcome = py.detach(move || match pool {
            Some(pool) => pool.install(|| run(&spec, slots, rows, work, 0, grain)),
            None => run(&spec, slots, rows, work, 0, usize::MAX),
        });
        Ok((arrays, outcome.map_err(internal)?))
    }
}

impl Arrays {
    fn clone_ref(&self, py: Python<'_>) -> Arrays {
        Arrays {
            visual: self.visual.clone_ref(py),
            scores: self.scores.clone_ref(py),
            geometry: self.geometry.clone_ref(py),
            target: self.target.clone_ref(py),
            target_vector: self.target_vector.clone_ref(py),
            reward: self.reward.clone_ref(py),
            terminated: self.terminated.clone_ref(py),
            truncated: self.truncated.clone_ref(py),
            info: std::array::from_fn(|k| self.info[k].clone_ref(py)),
            ended: self.ended.clone_ref(py),
        }
    }
}
