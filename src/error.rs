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
    /// Removing samples from [`NormalEquations`](crate::NormalEquations) would leave a
    /// negative sum of squares: the removed samples were not (all) added. Detected when the
    /// deficit exceeds rounding (a relative 1e-6 of the sums involved); a removed row that
    /// is tiny next to the accumulated ones cannot be told from rounding.
    #[error(
        "removing these samples would leave a negative sum of squares for feature {feature} \
         ({remaining:e}): they were not all added"
    )]
    RemovedMoreThanAdded {
        /// The feature (column of the Gram matrix; `n_features` is the intercept's column
        /// of ones).
        feature: usize,
        /// The diagonal entry `Σ w x²` the removal would leave.
        remaining: f64,
    },
    /// A finite value so large that the computation it enters would overflow (e.g. a
    /// reservoir state beyond the range of the f32 product).
    #[error(
        "{what} holds {value:e} at index {index}, beyond ±{limit:e}: the computation would overflow"
    )]
    OutOfRange {
        /// Which argument held it.
        what: &'static str,
        /// Flat index of the first offending element.
        index: usize,
        /// The value.
        value: f64,
        /// The largest magnitude accepted there.
        limit: f64,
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
    /// A model file or deserialized model is inconsistent (unparsable, wrong shapes,
    /// invalid values, broken invariants, a checksum that does not match): it was
    /// rejected instead of producing a wrong model.
    ///
    /// ```
    /// let e = resq::io::from_json_str::<resq::Readout>("{").unwrap_err();
    /// assert!(matches!(e, resq::Error::InvalidModel { .. }));
    /// assert!(std::error::Error::source(&e).is_some()); // the parser's own error
    /// ```
    #[error("invalid model data in {what}: {field} should be {expected}, found {found}")]
    InvalidModel {
        /// The model part that is inconsistent (`"reservoir"`, `"readout"`).
        what: &'static str,
        /// The field, as spelled in the file (`"weights.row_ptr"`), or `"file"` when the
        /// text does not parse.
        field: String,
        /// What it should be.
        expected: String,
        /// What was found.
        found: String,
        /// The underlying error, when there is one (the JSON parser's, an I/O error, the
        /// validation error of a part).
        #[source]
        source: Option<Box<dyn std::error::Error + Send + Sync + 'static>>,
    },
    /// A size whose memory cannot be allocated: its byte count overflows, exceeds what
    /// an allocation may be (`isize::MAX`), or the allocator refused it. Reported before
    /// anything is mutated, instead of aborting the process.
    ///
    /// ```
    /// let e = resq::NormalEquations::new(usize::MAX / 2, 1).unwrap_err();
    /// assert!(matches!(e, resq::Error::TooLarge { what: "normal equations", .. }));
    /// ```
    #[error("{what} needs {requested_bytes} bytes, which cannot be allocated")]
    TooLarge {
        /// What was to be allocated.
        what: &'static str,
        /// The bytes asked for (saturated at `u128::MAX` when even that overflows).
        requested_bytes: u128,
    },
    /// Reading or writing a model file failed.
    ///
    /// ```
    /// let e = resq::io::load_json::<resq::Readout>("/nonexistent/readout.json").unwrap_err();
    /// assert!(matches!(e, resq::Error::Io { .. }));
    /// ```
    #[error("I/O error on {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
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

/// Returns [`Error::NotFinite`] for the first NaN or infinite element of `values`, and
/// [`Error::OutOfRange`] for the first finite one beyond `±limit`.
pub(crate) fn check_bounded(what: &'static str, values: &[f64], limit: f64) -> Result<()> {
    match crate::simd::first_beyond_f64(values, limit) {
        None => Ok(()),
        Some(index) if values[index].is_finite() => Err(Error::OutOfRange {
            what,
            index,
            value: values[index],
            limit,
        }),
        Some(index) => Err(Error::NotFinite { what, index }),
    }
}

/// [`Error::InvalidModel`] without a source.
pub(crate) fn invalid_model(
    what: &'static str,
    field: impl Into<String>,
    expected: impl Into<String>,
    found: impl Into<String>,
) -> Error {
    Error::InvalidModel {
        what,
        field: field.into(),
        expected: expected.into(),
        found: found.into(),
        source: None,
    }
}

/// What a validation error says about a model's value, as the (field, expected, found)
/// of an [`Error::InvalidModel`].
#[cfg(feature = "serde")]
pub(crate) fn describe(e: &Error) -> (String, String, String) {
    match e {
        Error::InvalidModel {
            field,
            expected,
            found,
            ..
        } => (field.clone(), expected.clone(), found.clone()),
        Error::InvalidParameter {
            name,
            value,
            expected,
        } => ((*name).into(), (*expected).into(), value.clone()),
        Error::DimensionMismatch {
            what,
            expected,
            found,
        } => (
            (*what).into(),
            format!("length {expected}"),
            format!("length {found}"),
        ),
        Error::NotFinite { what, index } => (
            format!("{what}[{index}]"),
            "finite".into(),
            "NaN or infinite".into(),
        ),
        Error::TooLarge {
            what,
            requested_bytes,
        } => (
            (*what).into(),
            "a size that can be allocated".into(),
            format!("{requested_bytes} bytes"),
        ),
        other => ("value".into(), "valid".into(), other.to_string()),
    }
}

/// A part's validation error `e` as the model's [`Error::InvalidModel`]: its field
/// prefixed with `part.`, `e` kept as source.
#[cfg(feature = "serde")]
pub(crate) fn in_part(what: &'static str, part: &str, e: Error) -> Error {
    let (field, expected, found) = describe(&e);
    Error::InvalidModel {
        what,
        field: format!("{part}.{field}"),
        expected,
        found,
        source: Some(Box::new(e)),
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
