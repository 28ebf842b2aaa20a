//! The element type of every tensor in the model math.
//!
//! Production runs in `f32`; the gradient-check tests run the very same code in `f64`
//! so that central finite differences are accurate to ~1e-8 and can check every
//! parameter entry with tight tolerances. [`Real`] is the small set of operations the
//! model, layer and loss code needs on top of faer's `RealField` (which supplies the
//! arithmetic operators and what faer's matrix products require).

use faer::traits::RealField;

/// A real floating-point scalar usable by the model math: `f32` or `f64`.
pub trait Real:
    RealField + Copy + Default + Send + Sync + std::fmt::Debug + std::iter::Sum + 'static
{
    /// Converts from `f64` (rounding to nearest for `f32`).
    fn from_f64(value: f64) -> Self;
    /// Widens to `f64` (exact for both `f32` and `f64`).
    fn to_f64(self) -> f64;
    /// e^self.
    fn exp(self) -> Self;
    /// Natural logarithm.
    fn ln(self) -> Self;
    /// Square root.
    fn sqrt(self) -> Self;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> bool;

    /// max(self, 0): the ReLU.
    #[inline(always)]
    fn relu(self) -> Self {
        if self > Self::default() {
            self
        } else {
            Self::default()
        }
    }
}

macro_rules! impl_real {
    ($t:ty) => {
        impl Real for $t {
            #[inline(always)]
            fn from_f64(value: f64) -> Self {
                value as $t
            }
            #[inline(always)]
            fn to_f64(self) -> f64 {
                self as f64
            }
            #[inline(always)]
            fn exp(self) -> Self {
                <$t>::exp(self)
            }
            #[inline(always)]
            fn ln(self) -> Self {
                <$t>::ln(self)
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
        }
    };
}

impl_real!(f32);
impl_real!(f64);
