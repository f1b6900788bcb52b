//! The fitting configuration: [`Ridge`] (λ, intercept) and its [`Solver`].

#[cfg(doc)]
use super::{NormalEquations, Readout};
use crate::{Error, Result};

/// How the regularized normal equations `(MᵀM + λI) W = MᵀY` are solved.
///
/// ```
/// use resq::{Ridge, Solver};
/// let ridge = Ridge { solver: Solver::PseudoInverse { rcond: 1e-10 }, ..Ridge::default() };
/// assert!(ridge.validate().is_ok());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum Solver {
    /// Cholesky factorization (faer LLᵀ), O(n³/3). If the system is not numerically
    /// positive definite (a non-positive pivot, or squared pivots spanning more than
    /// `1/(n·ε)` both as they are and relative to their diagonal entries, so that a
    /// system that is only badly scaled is solved), [`NormalEquations::solve`] returns
    /// [`Error::Singular`].
    Cholesky,
    /// Eigen-based pseudo-inverse of the symmetric system (the paper's eq. (8)), O(n³)
    /// with a larger constant (≈ 10× Cholesky): eigenvalues below `rcond · λ_max` are
    /// treated as zero, giving the minimum-norm solution of the normal equations. The
    /// cutoff is relative to the largest eigenvalue, so with a huge λ it also drops the
    /// unpenalized intercept's direction (intercept ≈ 0); the Cholesky solvers do not.
    PseudoInverse {
        /// Relative eigenvalue cutoff, in (0, 1).
        rcond: f64,
    },
    /// Cholesky, falling back to [`Solver::PseudoInverse`] with this cutoff when the
    /// system is not positive definite. [`Readout::diagnostics`] tells which one ran.
    CholeskyOrPseudoInverse {
        /// Relative eigenvalue cutoff of the fallback, in (0, 1).
        rcond: f64,
    },
}

impl Solver {
    /// The default relative eigenvalue cutoff, `1e-12`: above the rounding noise of a
    /// Gram matrix built in f64 (≈ n·ε·λ_max), far below any eigenvalue that carries data.
    ///
    /// ```
    /// assert_eq!(resq::Solver::DEFAULT_RCOND, 1e-12);
    /// ```
    pub const DEFAULT_RCOND: f64 = 1e-12;

    /// The relative cutoff of the pseudo-inverse, if this solver can use one.
    ///
    /// ```
    /// use resq::Solver;
    /// assert_eq!(Solver::Cholesky.rcond(), None);
    /// assert_eq!(Solver::PseudoInverse { rcond: 1e-9 }.rcond(), Some(1e-9));
    /// ```
    pub fn rcond(&self) -> Option<f64> {
        match *self {
            Solver::Cholesky => None,
            Solver::PseudoInverse { rcond } | Solver::CholeskyOrPseudoInverse { rcond } => {
                Some(rcond)
            }
        }
    }
}

/// Ridge-regression configuration: minimizes `Σ w_t ‖y_t − W x_t − b‖² + λ ‖W‖²_F`.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `lambda` | `1e-6` | `≥ 0`, finite | ridge penalty λ on the weights (absolute, not scaled by the sample count); `0` is plain least squares |
/// | `fit_intercept` | `true` | — | fit an unpenalized bias `b` (the paper's column of 1's in `M`) |
/// | `solver` | `CholeskyOrPseudoInverse { rcond: 1e-12 }` | `rcond ∈ (0, 1)` | how the system is solved, see [`Solver`] |
///
/// **The intercept is not penalized**: the accumulator keeps the augmented Gram matrix of
/// `[x, 1]`, and λ is added to the diagonal of the `x` block only — the intercept's
/// row/column is left out of `λI`. This is algebraically the same as centring the data.
///
/// Why this default: reservoir states are strongly collinear, so a tiny λ (negligible
/// next to Gram diagonals of O(samples · state²)) keeps the system positive definite
/// without measurably biasing the fit; the intercept is on because neither states nor
/// returns are centred; and a degenerate window (e.g. a unit that never varies) then
/// gives the minimum-norm answer instead of an error — reported in
/// [`Readout::diagnostics`].
///
/// ```
/// use resq::Ridge;
/// let ridge = Ridge { lambda: 1e-3, ..Ridge::default() };
/// ridge.validate()?;
/// assert!(Ridge { lambda: -1.0, ..ridge }.validate().is_err());
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Ridge {
    /// Ridge penalty λ ≥ 0 on the weights (not on the intercept).
    pub lambda: f64,
    /// Whether to fit an (unpenalized) intercept.
    pub fit_intercept: bool,
    /// How to solve the normal equations.
    pub solver: Solver,
    /// Keeps this struct open to new fields: build it with `..` from a preset
    /// (`..Default::default()`), never field by field.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub non_exhaustive: crate::NonExhaustive,
}

impl Default for Ridge {
    /// `λ = 1e-6`, intercept, Cholesky with pseudo-inverse fallback (see the table on
    /// [`Ridge`]).
    ///
    /// ```
    /// let ridge = resq::Ridge::default();
    /// assert_eq!(ridge.lambda, 1e-6);
    /// assert!(ridge.fit_intercept);
    /// ```
    fn default() -> Self {
        Ridge {
            lambda: 1e-6,
            fit_intercept: true,
            solver: Solver::CholeskyOrPseudoInverse {
                rcond: Solver::DEFAULT_RCOND,
            },
            non_exhaustive: crate::NonExhaustive::default(),
        }
    }
}

impl Ridge {
    /// The paper's plain least squares, eq. (8): `λ = 0`, intercept (the column of 1's
    /// in `M`), Cholesky with the pseudo-inverse as fallback for a singular `MᵀM`.
    ///
    /// ```
    /// let ls = resq::Ridge::least_squares();
    /// assert_eq!(ls.lambda, 0.0);
    /// assert!(ls.fit_intercept);
    /// ```
    pub fn least_squares() -> Self {
        Ridge {
            lambda: 0.0,
            ..Ridge::default()
        }
    }

    /// Checks every field against the ranges of the table on [`Ridge`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `lambda` or `rcond`.
    ///
    /// ```
    /// use resq::{Ridge, Solver};
    /// assert!(Ridge::default().validate().is_ok());
    /// let bad = Ridge { solver: Solver::PseudoInverse { rcond: 0.0 }, ..Ridge::default() };
    /// assert!(bad.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        if !(self.lambda.is_finite() && self.lambda >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "lambda",
                value: self.lambda.to_string(),
                expected: "finite and >= 0",
            });
        }
        if let Some(rcond) = self.solver.rcond()
            && !(rcond > 0.0 && rcond < 1.0)
        {
            return Err(Error::InvalidParameter {
                name: "rcond",
                value: rcond.to_string(),
                expected: "in (0, 1)",
            });
        }
        Ok(())
    }
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(Ridge, "ridge");
