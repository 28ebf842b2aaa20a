//! RMSProp with global gradient-norm clipping and a linearly decaying learning rate
//! *(paper appendix C: RMSProp, lr 7e-4 decreased linearly)*.
//!
//! One step, for every parameter θ with gradient g (in this order):
//! 1. `‖g‖ = sqrt(Σ g²)` over the whole buffer (in f64). If it is not finite (any NaN
//!    or ±inf in g), the step is rejected with [`OptimError::NonFiniteGradient`] and
//!    neither the weights nor the optimizer state change.
//! 2. Clip: `g ← g · min(1, max_norm / ‖g‖)`, max_norm = 40 (A3C/IMPALA practice).
//! 3. `v ← α v + (1 - α) g²`, α = 0.99.
//! 4. `θ ← θ - lr_t · g / (sqrt(v) + ε)`, ε = 0.1 — **ε outside the square root**
//!    (PyTorch's `torch.optim.RMSprop` convention; TensorFlow's RMSProp puts it inside,
//!    `sqrt(v + ε)`, which with ε = 0.1 is a noticeably larger damping).
//! 5. `lr_t = lr · max(0, 1 - frames / total_frames)`, `frames` being the frames
//!    consumed before this step.

/// RMSProp hyperparameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RmsPropConfig {
    /// Initial learning rate (7e-4, the paper's).
    pub learning_rate: f64,
    /// Decay α of the squared-gradient average (0.99, A3C).
    pub alpha: f64,
    /// ε added to sqrt(v) (0.1, A3C; see the module doc for where it goes).
    pub eps: f64,
    /// Global gradient-norm clip (40, A3C/IMPALA).
    pub max_grad_norm: f64,
    /// Frames over which the learning rate decays linearly to 0 (the run's length).
    pub total_frames: u64,
}

impl RmsPropConfig {
    /// The paper's settings for a run of `total_frames` frames.
    pub fn paper(total_frames: u64) -> Self {
        Self {
            learning_rate: 7e-4,
            alpha: 0.99,
            eps: 0.1,
            max_grad_norm: 40.0,
            total_frames,
        }
    }

    /// The learning rate after `frames` frames: `lr · max(0, 1 - frames / total)`.
    pub fn learning_rate_at(&self, frames: u64) -> f64 {
        if self.total_frames == 0 {
            return 0.0;
        }
        let remaining = 1.0 - frames as f64 / self.total_frames as f64;
        self.learning_rate * remaining.max(0.0)
    }
}

/// Errors from an optimizer step or from restoring optimizer state.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OptimError {
    /// A buffer does not match the optimizer's parameter count.
    #[error("`{what}` holds {actual} values, the optimizer has {expected} parameters")]
    Length {
        /// Which buffer (`params`, `grads`, `square_avg`).
        what: &'static str,
        /// The optimizer's parameter count.
        expected: usize,
        /// Given length.
        actual: usize,
    },
    /// The gradient holds NaN or infinity; nothing was changed.
    #[error(
        "gradient entry {index} is {value}: step rejected, weights and optimizer state unchanged"
    )]
    NonFiniteGradient {
        /// First non-finite entry.
        index: usize,
        /// Its value.
        value: f32,
    },
    /// Restored optimizer state holds NaN, infinity or a negative average.
    #[error("optimizer state entry {index} is {value}, not a finite non-negative average")]
    InvalidState {
        /// First invalid entry.
        index: usize,
        /// Its value.
        value: f32,
    },
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepStats {
    /// ‖g‖ before clipping.
    pub grad_norm: f64,
    /// The factor the gradient was multiplied by (1 when not clipped).
    pub clip_scale: f64,
    /// The learning rate used.
    pub learning_rate: f64,
}

/// RMSProp state: the running average of squared gradients, one per parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct RmsProp {
    config: RmsPropConfig,
    /// v, `[num_params]`.
    square_avg: Vec<f32>,
    /// Steps taken.
    steps: u64,
}

impl RmsProp {
    /// Fresh state (v = 0) for `num_params` parameters.
    pub fn new(config: RmsPropConfig, num_params: usize) -> Self {
        Self {
            config,
            square_avg: vec![0.0; num_params],
            steps: 0,
        }
    }

    /// State restored from a checkpoint.
    pub fn from_state(
        config: RmsPropConfig,
        square_avg: Vec<f32>,
        steps: u64,
    ) -> Result<Self, OptimError> {
        if let Some((index, &value)) = square_avg
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || **v < 0.0)
        {
            return Err(OptimError::InvalidState { index, value });
        }
        Ok(Self {
            config,
            square_avg,
            steps,
        })
    }

    /// The hyperparameters.
    pub fn config(&self) -> &RmsPropConfig {
        &self.config
    }

    /// v, the squared-gradient averages.
    pub fn square_avg(&self) -> &[f32] {
        &self.square_avg
    }

    /// Steps taken so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// One step on `params` with gradient `grads` after `frames` frames (see the
    /// module doc). `grads` is not modified; the clip is applied on the fly.
    pub fn step(
        &mut self,
        params: &mut [f32],
        grads: &[f32],
        frames: u64,
    ) -> Result<StepStats, OptimError> {
        let expected = self.square_avg.len();
        for (what, actual) in [("params", params.len()), ("grads", grads.len())] {
            if actual != expected {
                return Err(OptimError::Length {
                    what,
                    expected,
                    actual,
                });
            }
        }
        // Global norm (f64: a sum of f32 squares cannot overflow), doubling as the
        // finiteness check.
        let grad_norm = grads
            .iter()
            .map(|&g| f64::from(g) * f64::from(g))
            .sum::<f64>()
            .sqrt();
        if !grad_norm.is_finite() {
            let (index, &value) = grads
                .iter()
                .enumerate()
                .find(|(_, g)| !g.is_finite())
                .unwrap_or((0, &f32::NAN));
            return Err(OptimError::NonFiniteGradient { index, value });
        }
        let clip_scale = if grad_norm > self.config.max_grad_norm {
            self.config.max_grad_norm / grad_norm
        } else {
            1.0
        };
        let learning_rate = self.config.learning_rate_at(frames);
        let (scale, alpha, eps, lr) = (
            clip_scale as f32,
            self.config.alpha as f32,
            self.config.eps as f32,
            learning_rate as f32,
        );
        for ((param, square), &gradient) in params.iter_mut().zip(&mut self.square_avg).zip(grads) {
            let gradient = gradient * scale;
            *square = alpha * *square + (1.0 - alpha) * gradient * gradient;
            *param -= lr * gradient / (square.sqrt() + eps);
        }
        self.steps += 1;
        Ok(StepStats {
            grad_norm,
            clip_scale,
            learning_rate,
        })
    }
}

/// How RMSProp moves one named tensor, read from its squared-gradient averages: the
/// diagnostic for tensors whose gradients are so small that ε, not `sqrt(v)`, sets their
/// step (then RMSProp is plain SGD with learning rate `lr / ε` for them).
#[derive(Clone, Debug, PartialEq)]
pub struct TensorStepScale {
    /// The tensor's name in the parameter layout.
    pub name: String,
    /// Elements.
    pub len: usize,
    /// Root mean square of the parameters.
    pub param_rms: f64,
    /// Root mean square of the gradient as RMSProp has seen it: `sqrt(mean v)`.
    pub grad_rms: f64,
    /// Share of elements with `sqrt(v) < ε` (their step is set mostly by ε).
    pub below_eps: f64,
    /// Mean of `sqrt(v) / (sqrt(v) + ε)`: 1 when every element's step is normalised by
    /// its own gradient scale, near 0 when ε dominates.
    pub normalisation: f64,
    /// Typical step relative to the parameters' scale at learning rate `lr`, with a
    /// gradient of its own RMS: `lr · RMS(sqrt(v) / (sqrt(v) + ε)) / param_rms`
    /// (infinite for a tensor that is all zeros).
    pub relative_step: f64,
}

/// [`TensorStepScale`] of every tensor of `layout`, from `params` and RMSProp's
/// `square_avg` (both as long as the layout), at learning rate `lr` and ε `eps`.
pub fn tensor_step_scales(
    layout: &crate::params::ParamLayout,
    params: &[f32],
    square_avg: &[f32],
    lr: f64,
    eps: f64,
) -> Result<Vec<TensorStepScale>, OptimError> {
    for (what, actual) in [("params", params.len()), ("square_avg", square_avg.len())] {
        if actual != layout.len() {
            return Err(OptimError::Length {
                what,
                expected: layout.len(),
                actual,
            });
        }
    }
    let scales = layout
        .entries()
        .iter()
        .map(|entry| {
            let range = entry.range();
            let n = entry.len().max(1) as f64;
            let mean_square = |values: &[f32]| {
                values
                    .iter()
                    .map(|&x| f64::from(x) * f64::from(x))
                    .sum::<f64>()
                    / n
            };
            let v = &square_avg[range.clone()];
            let param_rms = mean_square(&params[range]).sqrt();
            let grad_rms = (v.iter().map(|&x| f64::from(x)).sum::<f64>() / n).sqrt();
            let (mut below, mut normalisation, mut normalisation_sq) = (0usize, 0.0, 0.0);
            for &square in v {
                let root = f64::from(square).sqrt();
                below += usize::from(root < eps);
                let ratio = root / (root + eps);
                normalisation += ratio;
                normalisation_sq += ratio * ratio;
            }
            TensorStepScale {
                name: entry.name.clone(),
                len: entry.len(),
                param_rms,
                grad_rms,
                below_eps: below as f64 / n,
                normalisation: normalisation / n,
                relative_step: lr * (normalisation_sq / n).sqrt() / param_rms,
            }
        })
        .collect();
    Ok(scales)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> RmsPropConfig {
        RmsPropConfig::paper(1000)
    }

    /// Equal to f32 precision (relative 1e-6: a few ulps).
    fn close(a: f32, b: f64) -> bool {
        (f64::from(a) - b).abs() <= 1e-6 * b.abs().max(1e-3)
    }

    #[test]
    fn step_scales_read_each_tensor_of_the_layout() {
        use crate::params::{ParamInit, ParamLayout};
        let mut layout = ParamLayout::new("test");
        layout.push("a", &[2], ParamInit::Zeros);
        layout.push("b", &[2], ParamInit::Zeros);
        // a: v = 1/16 (sqrt 1/4 = eps), 9/16 (sqrt 3/4); b: v = 0 everywhere.
        let params = [3.0f32, 4.0, 1.0, -1.0];
        let square_avg = [0.0625f32, 0.5625, 0.0, 0.0];
        let scales = tensor_step_scales(&layout, &params, &square_avg, 1e-3, 0.25).unwrap();
        let a = &scales[0];
        assert_eq!((a.name.as_str(), a.len), ("a", 2));
        assert!((a.param_rms - 12.5f64.sqrt()).abs() < 1e-6);
        assert!((a.grad_rms - 0.3125f64.sqrt()).abs() < 1e-6);
        assert_eq!(a.below_eps, 0.0, "sqrt(v) = eps is not below it");
        assert!((a.normalisation - (0.5 + 0.75) / 2.0).abs() < 1e-6);
        let rms_ratio = ((0.25 + 0.5625) / 2.0f64).sqrt();
        assert!((a.relative_step - 1e-3 * rms_ratio / 12.5f64.sqrt()).abs() < 1e-9);
        let b = &scales[1];
        assert_eq!(
            (b.below_eps, b.normalisation, b.relative_step),
            (1.0, 0.0, 0.0)
        );
        assert!(matches!(
            tensor_step_scales(&layout, &params, &square_avg[..3], 1e-3, 0.25),
            Err(OptimError::Length {
                what: "square_avg",
                ..
            })
        ));
    }

    #[test]
    fn two_hand_computed_steps() {
        let mut optimizer = RmsProp::new(config(), 1);
        let mut params = [1.0f32];
        let stats = optimizer.step(&mut params, &[2.0], 0).unwrap();
        // v = 0.01 * 4 = 0.04, sqrt(v) + eps = 0.3, step = 7e-4 * 2 / 0.3
        assert!(close(optimizer.square_avg()[0], 0.04));
        assert!(close(params[0], 1.0 - 7e-4 * 2.0 / 0.3));
        assert_eq!(
            stats,
            StepStats {
                grad_norm: 2.0,
                clip_scale: 1.0,
                learning_rate: 7e-4
            }
        );
        // frames 500 of 1000: lr halves. v = 0.99 * 0.04 + 0.01 * 1 = 0.0496
        let before = f64::from(params[0]);
        let stats = optimizer.step(&mut params, &[-1.0], 500).unwrap();
        assert!((stats.learning_rate - 3.5e-4).abs() < 1e-12);
        assert!(close(optimizer.square_avg()[0], 0.0496));
        assert!(close(params[0], before + 3.5e-4 / (0.0496f64.sqrt() + 0.1)));
        assert_eq!(optimizer.steps(), 2);
    }

    #[test]
    fn gradients_above_the_norm_limit_are_scaled_to_it() {
        let mut optimizer = RmsProp::new(config(), 2);
        let mut params = [0.0f32, 0.0];
        // ‖(30, 40)‖ = 50 > 40: scaled by 0.8 to (24, 32)
        let stats = optimizer.step(&mut params, &[30.0, 40.0], 0).unwrap();
        assert_eq!(stats.grad_norm, 50.0);
        assert!((stats.clip_scale - 0.8).abs() < 1e-12);
        assert!(close(optimizer.square_avg()[0], 0.01 * 24.0 * 24.0));
        assert!(close(optimizer.square_avg()[1], 0.01 * 32.0 * 32.0));
        assert!(close(params[0], -7e-4 * 24.0 / (2.4 + 0.1)));
        assert!(close(params[1], -7e-4 * 32.0 / (3.2 + 0.1)));
    }

    #[test]
    fn a_non_finite_gradient_is_rejected_and_changes_nothing() {
        let mut optimizer = RmsProp::new(config(), 3);
        let mut params = [0.5f32, -0.5, 2.0];
        optimizer.step(&mut params, &[0.1, 0.2, 0.3], 0).unwrap();
        let (params_before, state_before) = (params, optimizer.clone());
        for (bad, index) in [
            ([0.1, f32::NAN, 0.3], 1),
            ([f32::INFINITY, 0.0, 0.0], 0),
            ([0.0, 0.0, f32::NEG_INFINITY], 2),
        ] {
            let error = optimizer.step(&mut params, &bad, 10).unwrap_err();
            assert!(
                matches!(error, OptimError::NonFiniteGradient { index: i, .. } if i == index),
                "{error}"
            );
            assert_eq!(params.map(f32::to_bits), params_before.map(f32::to_bits));
            assert_eq!(optimizer, state_before);
        }
    }

    #[test]
    fn learning_rate_decays_linearly_to_zero_and_stays_there() {
        let config = config();
        assert_eq!(config.learning_rate_at(0), 7e-4);
        assert!((config.learning_rate_at(250) - 5.25e-4).abs() < 1e-15);
        assert_eq!(config.learning_rate_at(1000), 0.0);
        assert_eq!(config.learning_rate_at(5000), 0.0);
        let mut optimizer = RmsProp::new(config, 1);
        let mut params = [1.0f32];
        optimizer.step(&mut params, &[3.0], 1000).unwrap();
        assert_eq!(params[0], 1.0);
    }

    #[test]
    fn mismatched_buffers_and_bad_state_are_errors() {
        let mut optimizer = RmsProp::new(config(), 2);
        let error = optimizer.step(&mut [0.0; 3], &[0.0; 2], 0).unwrap_err();
        assert_eq!(
            error,
            OptimError::Length {
                what: "params",
                expected: 2,
                actual: 3
            }
        );
        let error = RmsProp::from_state(config(), vec![0.1, -1.0], 5).unwrap_err();
        assert_eq!(
            error,
            OptimError::InvalidState {
                index: 1,
                value: -1.0
            }
        );
    }
}
