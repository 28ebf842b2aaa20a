//! The flat parameter buffer and its layout table.
//!
//! Every model keeps all of its parameters in one contiguous `[f32]` (or `[f64]` in the
//! gradient checks) so that weights travel over IPC and into checkpoints as one slice
//! and can be used in place. A [`ParamLayout`] names each tensor, gives its shape and
//! its offset in that buffer; gradients use the same layout. Weights are stored
//! `[in, out]` row-major so a layer computes `y = x W + b` on row-major activations.
//!
//! The layout's fingerprint ([`ParamLayout::layout_hash`]) is FNV-1a over the model
//! kind and every (name, shape) in order: two processes agree on it exactly when they
//! interpret a weight buffer the same way.

use std::ops::Range;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::fnv::Fnv1a64;
use crate::scalar::Real;

/// How a tensor is initialised by [`ParamLayout::initialise`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamInit {
    /// All zeros (biases).
    Zeros,
    /// He/Kaiming uniform, U(-sqrt(6 / fan_in), +sqrt(6 / fan_in)): keeps the
    /// activation variance constant through ReLU layers (He et al. 2015).
    HeUniform,
    /// Glorot/Xavier uniform scaled by `gain`,
    /// U(-gain sqrt(6 / (fan_in + fan_out)), +...): for layers without a ReLU. A small
    /// gain (0.01) on the policy head starts the policy near uniform.
    XavierUniform {
        /// Multiplier on the Glorot bound.
        gain: f64,
    },
}

/// One named tensor inside the flat buffer.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamEntry {
    /// Dotted name, e.g. `visual.weight`.
    pub name: String,
    /// Shape; weights are `[in, out]`, biases `[out]`.
    pub shape: Vec<usize>,
    /// Offset of the first element in the flat buffer.
    pub offset: usize,
    /// Initialisation rule.
    pub init: ParamInit,
}

impl ParamEntry {
    /// Number of elements.
    pub fn len(&self) -> usize {
        self.shape.iter().product()
    }

    /// True for a zero-sized tensor.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The element range of this tensor in the flat buffer.
    pub fn range(&self) -> Range<usize> {
        self.offset..self.offset + self.len()
    }

    /// Inputs feeding one output (first dimension of a weight; 1 for a vector).
    fn fan_in(&self) -> usize {
        if self.shape.len() >= 2 {
            self.shape[0]
        } else {
            1
        }
    }

    /// Outputs fed by one input (last dimension).
    fn fan_out(&self) -> usize {
        self.shape.last().copied().unwrap_or(1)
    }
}

/// Errors from looking up tensors in a parameter buffer.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ParamError {
    /// No tensor of this name exists in the layout.
    #[error("no parameter tensor named `{name}` in this layout")]
    UnknownTensor {
        /// The name asked for.
        name: String,
    },
    /// The buffer does not have the layout's length.
    #[error("parameter buffer holds {actual} values but the layout needs {expected}")]
    BufferLength {
        /// The layout's total length.
        expected: usize,
        /// The buffer's length.
        actual: usize,
    },
}

/// The layout table of a flat parameter buffer: named tensors with shapes and offsets.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamLayout {
    /// Model kind tag hashed into the fingerprint (e.g. `gcn`).
    kind_tag: String,
    entries: Vec<ParamEntry>,
    len: usize,
}

impl ParamLayout {
    /// An empty layout for a model kind (the tag enters the layout hash).
    pub fn new(kind_tag: &str) -> Self {
        Self {
            kind_tag: kind_tag.to_owned(),
            entries: Vec::new(),
            len: 0,
        }
    }

    /// Appends a tensor and returns its element range in the flat buffer.
    pub fn push(&mut self, name: &str, shape: &[usize], init: ParamInit) -> Range<usize> {
        let entry = ParamEntry {
            name: name.to_owned(),
            shape: shape.to_vec(),
            offset: self.len,
            init,
        };
        let range = entry.range();
        self.len = range.end;
        self.entries.push(entry);
        range
    }

    /// Total number of scalars (the parameter count).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the layout holds no scalars (the random policy).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The model kind tag.
    pub fn kind_tag(&self) -> &str {
        &self.kind_tag
    }

    /// All tensors in buffer order.
    pub fn entries(&self) -> &[ParamEntry] {
        &self.entries
    }

    /// The tensor of this name.
    pub fn entry(&self, name: &str) -> Result<&ParamEntry, ParamError> {
        self.entries
            .iter()
            .find(|entry| entry.name == name)
            .ok_or_else(|| ParamError::UnknownTensor {
                name: name.to_owned(),
            })
    }

    /// Stable fingerprint: FNV-1a 64 over the kind tag and each tensor's name and shape.
    pub fn layout_hash(&self) -> u64 {
        let mut hasher = Fnv1a64::new();
        hasher.write(self.kind_tag.as_bytes());
        hasher.write(&[0]);
        for entry in &self.entries {
            hasher.write(entry.name.as_bytes());
            hasher.write(&[0]);
            hasher.write_u64(entry.shape.len() as u64);
            for &dim in &entry.shape {
                hasher.write_u64(dim as u64);
            }
        }
        hasher.finish()
    }

    /// Checks that a buffer has this layout's length.
    pub fn check_len(&self, buffer_len: usize) -> Result<(), ParamError> {
        if buffer_len == self.len {
            Ok(())
        } else {
            Err(ParamError::BufferLength {
                expected: self.len,
                actual: buffer_len,
            })
        }
    }

    /// The tensor `name` inside `buffer`, without copying.
    pub fn view<'a, T>(&self, buffer: &'a [T], name: &str) -> Result<&'a [T], ParamError> {
        self.check_len(buffer.len())?;
        Ok(&buffer[self.entry(name)?.range()])
    }

    /// The tensor `name` inside `buffer`, mutable, without copying.
    pub fn view_mut<'a, T>(
        &self,
        buffer: &'a mut [T],
        name: &str,
    ) -> Result<&'a mut [T], ParamError> {
        self.check_len(buffer.len())?;
        let range = self.entry(name)?.range();
        Ok(&mut buffer[range])
    }

    /// A freshly initialised parameter buffer, deterministic in `seed`.
    ///
    /// Values are drawn in `f64` from one `ChaCha8Rng` stream in layout order and then
    /// rounded, so the `f32` and `f64` buffers for the same seed agree to `f32`
    /// precision.
    pub fn initialise<T: Real>(&self, seed: u64) -> Vec<T> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut values = vec![T::default(); self.len];
        for entry in &self.entries {
            let bound = match entry.init {
                ParamInit::Zeros => continue,
                ParamInit::HeUniform => (6.0 / entry.fan_in() as f64).sqrt(),
                ParamInit::XavierUniform { gain } => {
                    gain * (6.0 / (entry.fan_in() + entry.fan_out()) as f64).sqrt()
                }
            };
            for value in &mut values[entry.range()] {
                let unit: f64 = rng.random();
                *value = T::from_f64((2.0 * unit - 1.0) * bound);
            }
        }
        values
    }

    /// A zero buffer with this layout (for gradients).
    pub fn zeros<T: Real>(&self) -> Vec<T> {
        vec![T::default(); self.len]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn two_layer() -> ParamLayout {
        let mut layout = ParamLayout::new("test");
        layout.push("a.weight", &[3, 4], ParamInit::HeUniform);
        layout.push("a.bias", &[4], ParamInit::Zeros);
        layout.push(
            "head.weight",
            &[4, 2],
            ParamInit::XavierUniform { gain: 0.01 },
        );
        layout
    }

    #[test]
    fn offsets_are_contiguous_and_views_alias_the_buffer() {
        let layout = two_layer();
        assert_eq!(layout.len(), 12 + 4 + 8);
        assert_eq!(layout.entry("a.bias").unwrap().range(), 12..16);
        let mut buffer: Vec<f32> = (0..layout.len()).map(|i| i as f32).collect();
        assert_eq!(
            layout.view(&buffer, "a.bias").unwrap(),
            &[12.0, 13.0, 14.0, 15.0]
        );
        layout.view_mut(&mut buffer, "head.weight").unwrap()[0] = -1.0;
        assert_eq!(buffer[16], -1.0);
        assert_eq!(
            layout.view(&buffer, "nope"),
            Err(ParamError::UnknownTensor {
                name: "nope".into()
            })
        );
        assert_eq!(
            layout.view(&buffer[1..], "a.bias"),
            Err(ParamError::BufferLength {
                expected: 24,
                actual: 23
            })
        );
    }

    #[test]
    fn hash_depends_on_names_shapes_and_kind_only() {
        let base = two_layer().layout_hash();
        assert_eq!(base, two_layer().layout_hash());
        let mut other_shape = ParamLayout::new("test");
        other_shape.push("a.weight", &[4, 3], ParamInit::HeUniform);
        other_shape.push("a.bias", &[4], ParamInit::Zeros);
        other_shape.push(
            "head.weight",
            &[4, 2],
            ParamInit::XavierUniform { gain: 0.01 },
        );
        assert_ne!(base, other_shape.layout_hash());
        let mut other_kind = two_layer();
        other_kind.kind_tag = "other".into();
        assert_ne!(base, other_kind.layout_hash());
    }

    #[test]
    fn initialisation_is_seeded_bounded_and_precision_independent() {
        let layout = two_layer();
        let a: Vec<f32> = layout.initialise(7);
        let b: Vec<f32> = layout.initialise(7);
        let c: Vec<f32> = layout.initialise(8);
        let wide: Vec<f64> = layout.initialise(7);
        assert_eq!(a, b);
        assert_ne!(a, c);
        for (narrow, wide) in a.iter().zip(&wide) {
            assert_eq!(*narrow, *wide as f32);
        }
        let he_bound = (6.0f32 / 3.0).sqrt();
        assert!(a[..12].iter().all(|w| w.abs() <= he_bound && *w != 0.0));
        assert!(a[12..16].iter().all(|b| *b == 0.0));
        let policy_bound = 0.01 * (6.0f32 / 6.0).sqrt();
        assert!(a[16..].iter().all(|w| w.abs() <= policy_bound));
    }
}
