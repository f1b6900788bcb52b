//! Linear readouts fitted by ridge regression on streaming normal equations, paper
//! eq. (7)–(8).
//!
//! Three types, one per stage:
//!
//! - [`Ridge`] — the fitting configuration (λ, intercept, solver);
//! - [`NormalEquations`] — the O(n²)-memory accumulator of `MᵀM` and `MᵀY`, to which
//!   samples are added, from which they can be **removed** exactly (sliding windows), and
//!   which can be merged (parallel accumulation);
//! - [`Readout`] — the fitted map `y = W_out x + b_out` returned by
//!   [`NormalEquations::solve`].
//!
//! Online learners sit beside the batch path behind one [`Trainer`] trait (samples in,
//! a [`Readout`] out): [`RidgeTrainer`] (the accumulator and its [`Ridge`], the only one
//! that removes samples exactly), [`Rls`] (recursive least squares with forgetting,
//! O(n²) per sample) and [`Lms`] (least mean squares, normalized or not, O(n)).
//!
//! ```
//! use resq::{NormalEquations, Ridge};
//! // y = 2 x0 - x1 + 0.5, observed without noise.
//! let mut eq = NormalEquations::new(2, 1)?;
//! for (x0, x1) in [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 2.0)] {
//!     eq.add(&[x0, x1], &[2.0 * x0 - x1 + 0.5])?;
//! }
//! let readout = eq.solve(&Ridge::least_squares())?;
//! assert!((readout.weights()[0] - 2.0).abs() < 1e-12);
//! assert!((readout.intercept()[0] - 0.5).abs() < 1e-12);
//! assert!((readout.predict_scalar(&[3.0, 1.0])? - 5.5).abs() < 1e-12);
//! # Ok::<(), resq::Error>(())
//! ```

mod batch;
mod compensated;
mod linear;
mod lms;
mod normal_equations;
mod ridge;
mod rls;
mod solve;
mod stream;
#[cfg(test)]
pub(crate) mod tests;
mod trainer;

pub use batch::BatchSums;
pub use linear::Readout;
#[cfg(feature = "serde")]
pub(crate) use linear::ReadoutMirror;
pub use lms::{Lms, LmsConfig};
pub use normal_equations::NormalEquations;
pub use ridge::{Ridge, Solver};
pub use rls::{Rls, RlsConfig};
pub use solve::{FitDiagnostics, SolverUsed};
pub(crate) use stream::{GramPart, RowStream};
pub use trainer::{RidgeTrainer, Trainer};

use crate::{Error, Result};

/// Element types whose rows [`NormalEquations`] accumulates: `f32` and `f64` (sealed).
/// Sums are always kept in f64.
///
/// ```
/// use resq::readout::Element;
/// assert_eq!(1.5f32.to_f64(), 1.5);
/// assert!(!f64::NAN.is_finite_value());
/// ```
pub trait Element: Copy + Send + Sync + 'static + private::Sealed {
    /// Widens to f64 (exact for f32).
    fn to_f64(self) -> f64;
    /// Whether the value is neither NaN nor infinite.
    fn is_finite_value(self) -> bool {
        self.to_f64().is_finite()
    }
    /// Index of the first NaN or infinite value (vectorized scan).
    #[doc(hidden)]
    fn first_non_finite(values: &[Self]) -> Option<usize>;
    /// The values themselves if they already are f64 (then no conversion copy is made).
    #[doc(hidden)]
    fn as_f64s(values: &[Self]) -> Option<&[f64]> {
        let _ = values;
        None
    }
}
impl Element for f32 {
    fn to_f64(self) -> f64 {
        self as f64
    }
    fn first_non_finite(values: &[Self]) -> Option<usize> {
        crate::simd::first_non_finite_f32(values)
    }
}
impl Element for f64 {
    fn to_f64(self) -> f64 {
        self
    }
    fn as_f64s(values: &[Self]) -> Option<&[f64]> {
        Some(values)
    }
    fn first_non_finite(values: &[Self]) -> Option<usize> {
        crate::simd::first_non_finite_f64(values)
    }
}
mod private {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// An online learner's row width: the features, plus the constant 1 with an intercept.
fn augmented_dim(n_features: usize, fit_intercept: bool) -> Result<usize> {
    n_features
        .checked_add(usize::from(fit_intercept))
        .ok_or(Error::InvalidParameter {
            name: "n_features",
            value: n_features.to_string(),
            expected: "n_features + 1 to fit in usize",
        })
}

/// [`Error::InvalidParameter`] unless both sizes are at least 1.
fn check_sizes(n_features: usize, n_outputs: usize) -> Result<()> {
    for (name, value) in [("n_features", n_features), ("n_outputs", n_outputs)] {
        if value == 0 {
            return Err(Error::InvalidParameter {
                name,
                value: value.to_string(),
                expected: ">= 1",
            });
        }
    }
    Ok(())
}
