//! The crate's single error type.

/// Everything that can go wrong in resq, with the numbers that explain it.
///
/// Data-dependent failures (bad input, a singular system, a corrupt model file, an
/// environment that fails) are reported through this type; the value that caused the
/// failure and where it was found are part of the variant, so callers can act on them
/// without parsing messages.
///
/// ```
/// use resq::Error;
/// let e = Error::DimensionMismatch { what: "input", expected: 10, found: 9 };
/// assert_eq!(e.to_string(), "dimension mismatch in input: expected 10, found 9");
/// ```
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A hyperparameter is outside its valid range.
    #[error("invalid parameter {name} = {value}: expected {expected}")]
    InvalidParameter {
        /// Name of the parameter, as spelled in its config struct (`"leak_rate"`).
        name: &'static str,
        /// The offending value, formatted.
        value: String,
        /// The valid range, in words (`"in (0, 1]"`).
        expected: &'static str,
    },
    /// A vector or matrix has the wrong length or shape.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was measured (`"input"`, `"targets"`).
        what: &'static str,
        /// The length that was required.
        expected: usize,
        /// The length that was given.
        found: usize,
    },
    /// A value is NaN or infinite.
    #[error("non-finite value in {what} at index {index}")]
    NotFinite {
        /// Which argument held it.
        what: &'static str,
        /// Flat index of the first offending element.
        index: usize,
    },
    /// A linear system could not be solved: the (regularized) Gram matrix is not
    /// positive definite.
    #[error(
        "singular system: the {size}×{size} normal-equation matrix with ridge λ = {lambda} is not positive definite \
         (numerical rank ≈ {rank}, condition estimate {condition:e}); increase λ or use Solver::PseudoInverse"
    )]
    Singular {
        /// Size of the system.
        size: usize,
        /// The ridge parameter that was used.
        lambda: f64,
        /// Estimated numerical rank.
        rank: usize,
        /// Estimated 2-norm condition number (may be infinite).
        condition: f64,
    },
    /// There are not enough samples for the requested operation.
    #[error("not enough samples for {what}: need {needed}, have {available}")]
    NotEnoughSamples {
        /// The operation (`"solve"`, `"remove"`).
        what: &'static str,
        /// How many were needed.
        needed: usize,
        /// How many there are.
        available: usize,
    },
    /// A recursive estimator's inverse covariance is no longer positive definite (a
    /// quadratic form or a diagonal entry came out ≤ 0 or non-finite): its update was
    /// refused instead of producing NaN weights.
    #[error(
        "{what} lost positive definiteness after {samples} samples (value {value:e}); \
         restart it with a smaller delta, or a forgetting factor closer to 1"
    )]
    NotPositiveDefinite {
        /// The estimator (`"RLS inverse covariance"`).
        what: &'static str,
        /// Samples it had absorbed before the refused update.
        samples: u64,
        /// The offending quadratic form or diagonal entry.
        value: f64,
    },
    /// An iterative method did not converge.
    #[error("{what} did not converge in {iterations} iterations (last residual {residual:e})")]
    NoConvergence {
        /// The method (`"spectral radius (Arnoldi)"`).
        what: &'static str,
        /// Iterations spent.
        iterations: usize,
        /// Residual at the last iteration.
        residual: f64,
    },
    /// A deserialized model is inconsistent (wrong shapes, invalid values, broken
    /// invariants): it was rejected instead of producing a wrong model.
    #[error("invalid model data in {what}: {reason}")]
    InvalidModel {
        /// The part of the model that is inconsistent.
        what: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An [`Environment`](crate::Environment) returned an error; the agent's state was
    /// left consistent (the episode in progress is abandoned).
    #[error("environment error: {0}")]
    Environment(#[source] Box<dyn std::error::Error + Send + Sync + 'static>),
}

/// `Result` with the crate's [`Error`].
///
/// ```
/// fn half(x: usize) -> resq::Result<usize> { Ok(x / 2) }
/// assert_eq!(half(4).unwrap(), 2);
/// ```
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Returns [`Error::NotFinite`] for the first NaN or infinite element of `values`.
pub(crate) fn check_finite(what: &'static str, values: &[f64]) -> Result<()> {
    match crate::simd::first_non_finite_f64(values) {
        Some(index) => Err(Error::NotFinite { what, index }),
        None => Ok(()),
    }
}

/// Returns [`Error::DimensionMismatch`] unless `found == expected`.
pub(crate) fn check_len(what: &'static str, expected: usize, found: usize) -> Result<()> {
    if expected == found {
        Ok(())
    } else {
        Err(Error::DimensionMismatch {
            what,
            expected,
            found,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_is_send_sync_and_std_error() {
        fn assert_traits<T: Send + Sync + std::error::Error + 'static>() {}
        assert_traits::<Error>();
    }

    #[test]
    fn helpers_find_the_first_bad_element() {
        assert!(matches!(
            check_finite("x", &[1.0, f64::NAN, f64::INFINITY]),
            Err(Error::NotFinite {
                what: "x",
                index: 1
            })
        ));
        assert!(check_finite("x", &[0.0, -1.0]).is_ok());
        assert!(matches!(
            check_len("y", 3, 2),
            Err(Error::DimensionMismatch {
                what: "y",
                expected: 3,
                found: 2
            })
        ));
    }
}
