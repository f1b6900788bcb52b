//! Error metrics for predictions against targets: MSE, RMSE, MAE, NRMSE (with a choice of
//! [`Normalization`]), R², NRMSE at a forecast horizon and the valid prediction time of a
//! chaotic forecast.
//!
//! All take equal-length, non-empty, finite slices and compute in one or two O(T) passes.
//! So that no sum of squares can overflow (and return ∞, NaN or a wrong 0 as if it were
//! a score), every value must lie within ±√(f64::MAX / 8T) for T values (≈ 4.7·10¹⁵⁰ at
//! T = 10⁶); beyond that a metric is an [`Error::OutOfRange`] naming the value. Rescale
//! such data first.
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
use crate::error::{check_bounded, check_len};

/// The largest magnitude a metric over `count` values accepts: differences of two such
/// values square to at most 4L², and `count` of those sum to at most MAX / 2.
fn magnitude_limit(count: usize) -> f64 {
    (f64::MAX / (8.0 * count as f64)).sqrt()
}

/// Checks equal lengths, at least one sample, finiteness and the magnitude limit.
fn check(predictions: &[f64], targets: &[f64]) -> Result<()> {
    check_len("predictions", targets.len(), predictions.len())?;
    check_targets(targets)?;
    check_bounded("predictions", predictions, magnitude_limit(targets.len()))
}

/// [`check`] of the targets alone.
fn check_targets(targets: &[f64]) -> Result<()> {
    if targets.is_empty() {
        return Err(Error::NotEnoughSamples {
            what: "metric",
            needed: 1,
            available: 0,
        });
    }
    check_bounded("targets", targets, magnitude_limit(targets.len()))
}

/// `error / scale`, or [`Error::InvalidParameter`] (`scale`) if a scale too small (a
/// subnormal, say) makes the quotient overflow.
fn normalized(error: f64, scale: f64) -> Result<f64> {
    let quotient = error / scale;
    if quotient.is_finite() {
        Ok(quotient)
    } else {
        Err(Error::InvalidParameter {
            name: "scale",
            value: format!("{scale:e}"),
            expected: "large enough that the error divided by it stays finite",
        })
    }
}

/// Whether every target equals the first. Tested exactly: the rounded mean of equal
/// values need not equal them ([0.1; 3] has mean 0.1 + 1.4e-17), so their computed
/// variance would be a tiny positive number, not 0.
fn constant(targets: &[f64]) -> bool {
    targets.iter().all(|&y| y == targets[0])
}

/// Sum of squared residuals and of squared deviations of the targets from their mean
/// (exactly 0 for [`constant`] targets).
fn sums_of_squares(predictions: &[f64], targets: &[f64]) -> (f64, f64) {
    if constant(targets) {
        let res = predictions
            .iter()
            .zip(targets)
            .map(|(p, t)| (p - t) * (p - t))
            .sum();
        return (res, 0.0);
    }
    let mean = targets.iter().sum::<f64>() / targets.len() as f64;
    predictions
        .iter()
        .zip(targets)
        .fold((0.0, 0.0), |(res, tot), (p, t)| {
            (res + (p - t) * (p - t), tot + (t - mean) * (t - mean))
        })
}

/// [`Error::InvalidParameter`] unless `value` is finite and > 0.
fn check_positive(name: &'static str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::InvalidParameter {
            name,
            value: value.to_string(),
            expected: "finite and > 0",
        })
    }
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
/// empty, [`Error::NotFinite`] for NaN/∞, [`Error::OutOfRange`] for a value beyond the
/// [magnitude limit](self).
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
    Ok(normalized(res, tot)?.sqrt())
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
    Ok(1.0 - normalized(res, tot)?)
}

/// Root mean squared error `√MSE`.
///
/// # Errors
/// As [`mse`].
///
/// ```
/// assert_eq!(resq::metrics::rmse(&[3.0, 0.0], &[0.0, 4.0])?, 12.5f64.sqrt());
/// # Ok::<(), resq::Error>(())
/// ```
pub fn rmse(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    mse(predictions, targets).map(f64::sqrt)
}

/// Mean absolute error `Σ |p_t − y_t| / T`.
///
/// # Errors
/// As [`mse`].
///
/// ```
/// assert_eq!(resq::metrics::mae(&[1.0, -1.0], &[0.0, 1.0])?, 1.5);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn mae(predictions: &[f64], targets: &[f64]) -> Result<f64> {
    check(predictions, targets)?;
    let sum: f64 = predictions
        .iter()
        .zip(targets)
        .map(|(p, t)| (p - t).abs())
        .sum();
    Ok(sum / targets.len() as f64)
}

/// What an RMSE is divided by in [`nrmse_with`].
///
/// The default is [`Std`](Self::Std), the population standard deviation of the targets:
/// it makes the score scale-free and gives the mean predictor exactly 1, which is what
/// Jaeger's NRMSE reports, so results compare across papers. ReservoirPy's `nrmse`
/// divides by max − min by default (its `norm="minmax"`: [`Range`](Self::Range)), by the
/// variance with `norm="var"` ([`Variance`](Self::Variance)) and by the mean with
/// `norm="mean"` ([`Mean`](Self::Mean) for a positive mean); Jaeger's σ is its
/// `norm_value=y.std()`.
///
/// ```
/// use resq::metrics::Normalization;
/// assert_eq!(Normalization::default(), Normalization::Std);
/// assert_eq!(Normalization::Range.scale(&[1.0, 3.0, 2.0])?, 2.0);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Normalization {
    /// Population standard deviation σ of the targets (divisor T).
    #[default]
    Std,
    /// Population variance σ²: RMSE / σ² (not √MSE / σ), as ReservoirPy's `norm="var"`.
    Variance,
    /// max − min of the targets.
    Range,
    /// |mean| of the targets.
    Mean,
}

impl Normalization {
    /// The scale of `targets` under this normalization. O(T).
    ///
    /// # Errors
    /// [`Error::NotEnoughSamples`] if empty, [`Error::NotFinite`] for NaN/∞,
    /// [`Error::OutOfRange`] beyond the [magnitude limit](self),
    /// [`Error::InvalidParameter`] (`targets`) if the scale is 0.
    ///
    /// ```
    /// use resq::metrics::Normalization;
    /// assert_eq!(Normalization::Std.scale(&[1.0, 3.0])?, 1.0);
    /// assert_eq!(Normalization::Mean.scale(&[-1.0, -3.0])?, 2.0);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn scale(self, targets: &[f64]) -> Result<f64> {
        check_targets(targets)?;
        let t = targets.len() as f64;
        let mean = targets.iter().sum::<f64>() / t;
        let variance = || {
            if constant(targets) {
                return 0.0;
            }
            targets.iter().map(|y| (y - mean) * (y - mean)).sum::<f64>() / t
        };
        let scale = match self {
            Normalization::Std => variance().sqrt(),
            Normalization::Variance => variance(),
            Normalization::Range => {
                let (lo, hi) = targets
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &y| {
                        (lo.min(y), hi.max(y))
                    });
                hi - lo
            }
            Normalization::Mean => mean.abs(),
        };
        if scale > 0.0 {
            Ok(scale)
        } else {
            Err(Error::InvalidParameter {
                name: "targets",
                value: format!("{self:?} scale 0"),
                expected: "targets with a non-zero scale",
            })
        }
    }
}

/// `RMSE / scale(targets)` for the chosen [`Normalization`]; [`nrmse`] is
/// `nrmse_with(.., Normalization::Std)`.
///
/// # Errors
/// As [`mse`], plus [`Error::InvalidParameter`] (`targets`) for a zero scale, or (`scale`)
/// for one so small (subnormal) that the quotient overflows.
///
/// ```
/// use resq::metrics::{Normalization, nrmse_with};
/// assert_eq!(nrmse_with(&[2.0, 2.0], &[1.0, 3.0], Normalization::Range)?, 0.5);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn nrmse_with(
    predictions: &[f64],
    targets: &[f64],
    normalization: Normalization,
) -> Result<f64> {
    let rmse = rmse(predictions, targets)?;
    normalized(rmse, normalization.scale(targets)?)
}

/// NRMSE at a forecast horizon over several free runs: the RMSE, across runs, of the
/// error at step `horizon` (1-based) of each run, divided by `scale` (typically the
/// standard deviation of the whole series, [`Normalization::scale`]). With `horizon` 84
/// on Mackey–Glass this is Jaeger's NRMSE84. `predictions` and `targets` are row-major
/// runs × `run_len`. O(runs).
///
/// # Errors
/// [`Error::DimensionMismatch`] for different lengths or a length that is not a multiple
/// of `run_len`; [`Error::InvalidParameter`] if `horizon` is 0 or exceeds `run_len`, or
/// `scale` is not finite and > 0 (or so small that the quotient overflows);
/// [`Error::NotEnoughSamples`] for no run; [`Error::NotFinite`] / [`Error::OutOfRange`] as
/// [`mse`].
///
/// ```
/// // Two runs of 3 steps; at step 2 the errors are 1 and −1.
/// let p = [0.0, 1.0, 0.0, 0.0, -1.0, 0.0];
/// let y = [0.0; 6];
/// assert_eq!(resq::metrics::nrmse_at_horizon(&p, &y, 3, 2, 2.0)?, 0.5);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn nrmse_at_horizon(
    predictions: &[f64],
    targets: &[f64],
    run_len: usize,
    horizon: usize,
    scale: f64,
) -> Result<f64> {
    if horizon == 0 || horizon > run_len {
        return Err(Error::InvalidParameter {
            name: "horizon",
            value: horizon.to_string(),
            expected: "in 1..=run_len",
        });
    }
    check_positive("scale", scale)?;
    check(predictions, targets)?;
    let runs = targets.len() / run_len;
    check_len("targets", runs * run_len, targets.len())?;
    let at = |v: &[f64]| -> Vec<f64> {
        v.chunks_exact(run_len)
            .map(|run| run[horizon - 1])
            .collect()
    };
    normalized(rmse(&at(predictions), &at(targets))?, scale)
}

/// The threshold on the normalized error used by [`valid_prediction_steps`] by default:
/// 0.4, as in Pathak et al. (2018) and the reservoir-forecasting papers after them.
///
/// ```
/// assert_eq!(resq::metrics::VALID_TIME_THRESHOLD, 0.4);
/// ```
pub const VALID_TIME_THRESHOLD: f64 = 0.4;

/// Valid prediction time of a closed-loop forecast, in steps: the number of leading steps
/// whose normalized error `e(t) = √(Σᵢ (p_i(t) − y_i(t))² / Σᵢ σᵢ²)` stays ≤ `threshold`,
/// σᵢ² being the variance of target component i over the whole run. Rows are
/// row-major steps × `dim`. Multiply by the sample spacing and the largest Lyapunov
/// exponent to get Lyapunov times ([`lyapunov_times`]). O(steps · dim).
///
/// # Errors
/// As [`mse`]; [`Error::InvalidParameter`] for `dim = 0`, a threshold that is not finite
/// and > 0, or constant targets; [`Error::DimensionMismatch`] for a length that is not a
/// multiple of `dim`.
///
/// ```
/// use resq::metrics::{VALID_TIME_THRESHOLD, valid_prediction_steps};
/// let y = [1.0, -1.0, 1.0, -1.0]; // σ = 1
/// let p = [1.0, -1.0, 0.0, 0.0];  // error 1 from step 3 on
/// assert_eq!(valid_prediction_steps(&p, &y, 1, VALID_TIME_THRESHOLD)?, 2);
/// # Ok::<(), resq::Error>(())
/// ```
pub fn valid_prediction_steps(
    predictions: &[f64],
    targets: &[f64],
    dim: usize,
    threshold: f64,
) -> Result<usize> {
    if dim == 0 {
        return Err(Error::InvalidParameter {
            name: "dim",
            value: "0".into(),
            expected: ">= 1",
        });
    }
    check_positive("threshold", threshold)?;
    check(predictions, targets)?;
    let steps = targets.len() / dim;
    check_len("targets", steps * dim, targets.len())?;
    let total_variance: f64 = (0..dim)
        .map(|i| {
            let component: Vec<f64> = targets.iter().skip(i).step_by(dim).copied().collect();
            Normalization::Variance.scale(&component).unwrap_or(0.0)
        })
        .sum();
    if total_variance == 0.0 {
        return Err(constant_targets());
    }
    let valid = predictions
        .chunks_exact(dim)
        .zip(targets.chunks_exact(dim))
        .take_while(|(p, y)| {
            let sq: f64 = p.iter().zip(*y).map(|(a, b)| (a - b) * (a - b)).sum();
            (sq / total_variance).sqrt() <= threshold
        })
        .count();
    Ok(valid)
}

/// Converts a number of steps to Lyapunov times: `steps · sample_spacing · λ_max`.
///
/// # Errors
/// [`Error::InvalidParameter`] naming `sample_spacing` or `lyapunov_exponent` unless it
/// is finite and > 0 (a chaotic series has a positive largest exponent; a zero or
/// negative one would turn any valid time into 0 or a negative number);
/// [`Error::OutOfRange`] if the product overflows.
///
/// ```
/// use resq::metrics::lyapunov_times;
/// let t = lyapunov_times(100, 0.02, resq::datasets::LORENZ_LYAPUNOV_EXPONENT)?;
/// assert!((t - 1.812).abs() < 1e-12);
/// assert!(lyapunov_times(100, -0.02, 0.906).is_err());
/// # Ok::<(), resq::Error>(())
/// ```
pub fn lyapunov_times(steps: usize, sample_spacing: f64, lyapunov_exponent: f64) -> Result<f64> {
    for (name, value) in [
        ("sample_spacing", sample_spacing),
        ("lyapunov_exponent", lyapunov_exponent),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::InvalidParameter {
                name,
                value: value.to_string(),
                expected: "finite and > 0",
            });
        }
    }
    let times = steps as f64 * sample_spacing * lyapunov_exponent;
    if times.is_finite() {
        Ok(times)
    } else {
        Err(Error::OutOfRange {
            what: "Lyapunov times (steps · sample_spacing · lyapunov_exponent overflows)",
            index: 0,
            value: sample_spacing * lyapunov_exponent,
            limit: f64::MAX / (steps.max(1) as f64),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_targets_whose_mean_rounds_are_constant() {
        // 0.1 · 3 / 3 rounds to 0.1 + 1.4e-17: their computed variance is not 0.
        let (y, p) = ([0.1; 3], [0.2; 3]);
        let constant = |r: Result<f64>| {
            matches!(
                r,
                Err(Error::InvalidParameter {
                    name: "targets",
                    ..
                })
            )
        };
        assert!(constant(nrmse(&p, &y)), "{:?}", nrmse(&p, &y));
        assert!(constant(r2(&p, &y)));
        for n in [
            Normalization::Std,
            Normalization::Variance,
            Normalization::Range,
        ] {
            assert!(constant(n.scale(&y)), "{n:?}");
            assert!(constant(nrmse_with(&p, &y, n)), "{n:?}");
        }
        assert!((Normalization::Mean.scale(&y).unwrap() - 0.1).abs() < 1e-16);
        assert!(matches!(
            valid_prediction_steps(&p, &y, 1, 0.4),
            Err(Error::InvalidParameter {
                name: "targets",
                ..
            })
        ));
        // One target apart is not constant: its variance is tiny but real.
        let near = [0.1, 0.1, 0.1 + 1e-15];
        assert!(nrmse(&p, &near).unwrap() > 1e13);
    }

    #[test]
    fn lyapunov_times_that_overflow_are_out_of_range() {
        assert!(matches!(
            lyapunov_times(10, 1e200, 1e200),
            Err(Error::OutOfRange { .. })
        ));
        assert!(matches!(
            lyapunov_times(usize::MAX, 1e300, 1.0),
            Err(Error::OutOfRange { .. })
        ));
        assert!((lyapunov_times(2, 1e150, 1e150).unwrap() / 2e300 - 1.0).abs() < 1e-15);
    }

    #[test]
    fn lyapunov_times_by_hand_and_bad_rates_rejected() {
        // 250 steps of 0.01 time units at λ = 0.9: 2.5 time units, 2.25 Lyapunov times.
        assert!((lyapunov_times(250, 0.01, 0.9).unwrap() - 2.25).abs() < 1e-12);
        assert_eq!(lyapunov_times(0, 0.01, 0.9).unwrap(), 0.0);
        for (spacing, exponent, name) in [
            (0.0, 0.9, "sample_spacing"),
            (f64::NAN, 0.9, "sample_spacing"),
            (0.01, -0.9, "lyapunov_exponent"),
            (0.01, f64::INFINITY, "lyapunov_exponent"),
        ] {
            match lyapunov_times(10, spacing, exponent) {
                Err(Error::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
                other => panic!("{spacing}, {exponent}: {other:?}"),
            }
        }
    }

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
    fn values_whose_squares_would_overflow_are_out_of_range() {
        let out_of_range = |r: Result<f64>| matches!(r, Err(Error::OutOfRange { .. }));
        // The cases that used to return ∞, NaN or a constant-target score of 0 / 1.
        assert!(out_of_range(mse(&[1.5e154], &[-1.5e154])));
        assert!(out_of_range(rmse(&[1e200], &[-1e200])));
        assert!(out_of_range(mae(&[1.7e308], &[-1.7e308])));
        assert!(out_of_range(nrmse(&[0.0, 0.0], &[1e200, -1e200])));
        assert!(out_of_range(nrmse(&[1.7e308; 2], &[1.7e308; 2])));
        assert!(out_of_range(r2(&[1.7e308; 2], &[1.7e308; 2])));
        assert!(matches!(
            Normalization::Std.scale(&[1.7e308; 2]),
            Err(Error::OutOfRange {
                what: "targets",
                ..
            })
        ));
        let wide = [1e160, 1e6, -1e160, -1e6];
        assert!(matches!(
            valid_prediction_steps(&[1e160, 0.0, -1e160, 1.0], &wide, 2, 0.4),
            Err(Error::OutOfRange {
                what: "targets",
                index: 0,
                ..
            })
        ));
        // The limit for T values, and values just inside it: finite results.
        let limit = magnitude_limit(2);
        assert!((limit - (f64::MAX / 16.0).sqrt()).abs() <= 1e-15 * limit);
        let inside = 0.999 * limit;
        let m = mse(&[inside, -inside], &[-inside, inside]).unwrap();
        assert!(m.is_finite() && m > 0.0);
        assert!(nrmse(&[0.0, 0.0], &[inside, -inside]).unwrap() == 1.0);
        assert!(out_of_range(mse(&[1.001 * limit, 0.0], &[0.0, 0.0])));
    }

    #[test]
    fn a_scale_too_small_to_divide_by_is_an_error() {
        let tiny_scale =
            |r: Result<f64>| matches!(r, Err(Error::InvalidParameter { name: "scale", .. }));
        assert!(tiny_scale(nrmse_with(
            &[1.0, -1.0],
            &[1e-320, -5e-321],
            Normalization::Mean
        )));
        assert!(tiny_scale(nrmse_at_horizon(&[1.0], &[0.0], 1, 1, 5e-324)));
        // Targets whose variance is subnormal against errors of order 1.
        assert!(tiny_scale(r2(&[1.0, 1.0], &[1e-161, -1e-161])));
        let big = nrmse_at_horizon(&[1.0], &[0.0], 1, 1, 1e-300).unwrap();
        assert!((big / 1e300 - 1.0).abs() < 1e-15);
    }

    #[test]
    fn normalizations_against_hand_computed_scales() {
        let y = [1.0, 2.0, 3.0, 6.0]; // mean 3, variance (4+1+0+9)/4 = 3.5, range 5
        let p = [2.0, 2.0, 2.0, 2.0]; // MSE (1+0+1+16)/4 = 4.5
        let rmse_value = 4.5f64.sqrt();
        assert_eq!(rmse(&p, &y).unwrap(), rmse_value);
        assert!(
            (nrmse_with(&p, &y, Normalization::Std).unwrap() - rmse_value / 3.5f64.sqrt()).abs()
                < 1e-15
        );
        assert!(
            (nrmse_with(&p, &y, Normalization::Variance).unwrap() - rmse_value / 3.5).abs() < 1e-15
        );
        assert!(
            (nrmse_with(&p, &y, Normalization::Range).unwrap() - rmse_value / 5.0).abs() < 1e-15
        );
        assert!(
            (nrmse_with(&p, &y, Normalization::Mean).unwrap() - rmse_value / 3.0).abs() < 1e-15
        );
        assert_eq!(
            nrmse_with(&p, &y, Normalization::default()).unwrap(),
            nrmse(&p, &y).unwrap()
        );
        assert_eq!(mae(&p, &y).unwrap(), (1.0 + 0.0 + 1.0 + 4.0) / 4.0);
    }

    #[test]
    fn horizon_and_valid_time_pick_the_right_steps() {
        // 3 runs × 4 steps; errors at step 3: 3, 0, −4 → RMSE √(25/3).
        let mut p = [0.0; 12];
        let y = [0.0; 12];
        p[2] = 3.0;
        p[10] = -4.0;
        p[3] = 100.0; // step 4 must not count
        let got = nrmse_at_horizon(&p, &y, 4, 3, 1.0).unwrap();
        assert!((got - (25.0f64 / 3.0).sqrt()).abs() < 1e-15);
        assert!(nrmse_at_horizon(&p, &y, 4, 5, 1.0).is_err());
        assert!(nrmse_at_horizon(&p, &y, 5, 1, 1.0).is_err());
        // Two components with variances 1 and 0: error norm over √1.
        let y2 = [1.0, 5.0, -1.0, 5.0, 1.0, 5.0, -1.0, 5.0];
        let p2 = [1.0, 5.3, -1.0, 5.0, 1.0, 5.5, -1.0, 5.0];
        assert_eq!(valid_prediction_steps(&p2, &y2, 2, 0.4).unwrap(), 2);
        assert_eq!(valid_prediction_steps(&p2, &y2, 2, 0.6).unwrap(), 4);
    }

    #[test]
    fn nrmse_squared_is_one_minus_r2() {
        let p = [0.9, 2.2, 2.7, 4.1];
        let t = [1.0, 2.0, 3.0, 4.0];
        let n = nrmse(&p, &t).unwrap();
        assert!((n * n - (1.0 - r2(&p, &t).unwrap())).abs() < 1e-15);
    }
}
