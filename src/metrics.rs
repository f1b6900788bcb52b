//! Error metrics for predictions against targets: MSE, NRMSE and R².
//!
//! All take equal-length, non-empty, finite slices and compute in one or two O(T) passes.
//!
//! ```
//! use resq::metrics::{mse, nrmse, r2};
//! let targets = [1.0, 2.0, 3.0];
//! assert_eq!(mse(&targets, &targets)?, 0.0);
//! assert_eq!(nrmse(&targets, &targets)?, 0.0);
//! assert_eq!(r2(&targets, &targets)?, 1.0);
//! # Ok::<(), resq::Error>(())
//! ```

use crate::Error;
use crate::Result;
use crate::error::{check_finite, check_len};

/// Checks equal lengths, at least one sample and finiteness.
fn check(predictions: &[f64], targets: &[f64]) -> Result<()> {
    check_len("predictions", targets.len(), predictions.len())?;
    if targets.is_empty() {
        return Err(Error::NotEnoughSamples {
            what: "metric",
            needed: 1,
            available: 0,
        });
    }
    check_finite("predictions", predictions)?;
    check_finite("targets", targets)
}

/// Sum of squared residuals and of squared deviations of the targets from their mean.
fn sums_of_squares(predictions: &[f64], targets: &[f64]) -> (f64, f64) {
    let mean = targets.iter().sum::<f64>() / targets.len() as f64;
    predictions
        .iter()
        .zip(targets)
        .fold((0.0, 0.0), |(res, tot), (p, t)| {
            (res + (p - t) * (p - t), tot + (t - mean) * (t - mean))
        })
}

fn constant_targets() -> Error {
    Error::InvalidParameter {
        name: "targets",
        value: "constant".to_string(),
        expected: "targets with non-zero variance",
    }
}

/// Mean squared error `Σ (p_t − y_t)² / T`.
///
/// # Errors
/// [`Error::DimensionMismatch`] for different lengths, [`Error::NotEnoughSamples`] if
/// empty, [`Error::NotFinite`] for NaN/∞.
///
/// ```
/// assert_eq!(resq::metrics::mse(&[1.0, 3.0], &[0.0, 1.0])?, 2.5);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn mse(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    check(predictions, targets)?;
    let sum: f64 = predictions
        .iter()
        .zip(targets)
        .map(|(p, t)| (p - t) * (p - t))
        .sum();
    Ok(sum / targets.len() as f64)
}

/// Normalized root mean squared error: `√MSE / σ(targets)`, normalized by the targets'
/// **population standard deviation** (divisor T). 0 is perfect; 1 is what predicting
/// the targets' mean scores.
///
/// # Errors
/// As [`mse`], plus [`Error::InvalidParameter`] (name `"targets"`) if the targets are
/// constant (σ = 0).
///
/// ```
/// // Predicting the mean gives NRMSE 1.
/// assert_eq!(resq::metrics::nrmse(&[2.0, 2.0], &[1.0, 3.0])?, 1.0);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn nrmse(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    check(predictions, targets)?;
    let (res, tot) = sums_of_squares(predictions, targets);
    if tot == 0.0 {
        return Err(constant_targets());
    }
    Ok((res / tot).sqrt())
}

/// Coefficient of determination `R² = 1 − SS_res / SS_tot` (1 is perfect, 0 is the
/// mean's score, negative is worse than the mean).
///
/// # Errors
/// As [`nrmse`].
///
/// ```
/// assert_eq!(resq::metrics::r2(&[1.0, 3.0], &[1.0, 3.0])?, 1.0);
/// assert_eq!(resq::metrics::r2(&[2.0, 2.0], &[1.0, 3.0])?, 0.0);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn r2(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    check(predictions, targets)?;
    let (res, tot) = sums_of_squares(predictions, targets);
    if tot == 0.0 {
        return Err(constant_targets());
    }
    Ok(1.0 - res / tot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_inputs_are_typed_errors() {
        assert!(matches!(
            mse(&[1.0], &[1.0, 2.0]),
            Err(Error::DimensionMismatch { .. })
        ));
        assert!(matches!(mse(&[], &[]), Err(Error::NotEnoughSamples { .. })));
        assert!(matches!(
            r2(&[f64::NAN], &[1.0]),
            Err(Error::NotFinite {
                what: "predictions",
                index: 0
            })
        ));
        assert!(matches!(
            nrmse(&[1.0, 2.0], &[1.0, 1.0]),
            Err(Error::InvalidParameter { .. })
        ));
    }

    #[test]
    fn nrmse_squared_is_one_minus_r2() {
        let p = [0.9, 2.2, 2.7, 4.1];
        let t = [1.0, 2.0, 3.0, 4.0];
        let n = nrmse(&p, &t).unwrap();
        assert!((n * n - (1.0 - r2(&p, &t).unwrap())).abs() < 1e-15);
    }
}
