//! Generated benchmark series (no downloads): Mackey–Glass, NARMA-10/30, Lorenz,
//! Rössler, Hénon and logistic maps, and [`forecast_pairs`] to turn a series into
//! k-step-ahead (input, target) pairs.
//!
//! Every generator is deterministic given its parameters (and, for Mackey–Glass's
//! initial history and NARMA's inputs, the [`SeededRng`](crate::SeededRng) passed in).
//! Multi-dimensional series are row-major (time × dimension).
//!
//! ```
//! use resq::datasets::{forecast_pairs, logistic};
//! let x = logistic(3.9, 0.5, 100)?;
//! let (inputs, targets) = forecast_pairs(&x, 1, 1)?;
//! assert_eq!(targets[0], inputs[1]);
//! # Ok::<(), resq::Error>(())
//! ```

mod flows;
mod mackey_glass;
mod maps;
mod narma;

pub use flows::{FlowSampling, LORENZ_LYAPUNOV_EXPONENT, Lorenz, Rossler, lorenz, rossler};
pub use mackey_glass::{MackeyGlass, mackey_glass};
pub use maps::{henon, logistic};
pub use narma::{Narma, narma};

use crate::{Error, Result};

/// Splits a series (row-major T × `dim`) into k-step-ahead pairs: inputs s(0), …,
/// s(T−k−1) and targets s(k), …, s(T−1), both row-major (T−k) × dim. O(T · dim).
///
/// # Errors
/// [`Error::InvalidParameter`] if `dim` or `k` is 0; [`Error::DimensionMismatch`] if the
/// length is not a multiple of `dim`; [`Error::NotFinite`] for a NaN or infinite value;
/// [`Error::NotEnoughSamples`] if T ≤ k.
///
/// ```
/// let (u, y) = resq::datasets::forecast_pairs(&[1.0, 2.0, 3.0, 4.0], 1, 2)?;
/// assert_eq!((u, y), (vec![1.0, 2.0], vec![3.0, 4.0]));
/// # Ok::<(), resq::Error>(())
/// ```
pub fn forecast_pairs(series: &[f64], dim: usize, k: usize) -> Result<(Vec<f64>, Vec<f64>)> {
    for (name, value) in [("dim", dim), ("k", k)] {
        if value == 0 {
            return Err(Error::InvalidParameter {
                name,
                value: "0".into(),
                expected: ">= 1",
            });
        }
    }
    let steps = series.len() / dim;
    crate::error::check_len("series", steps * dim, series.len())?;
    crate::error::check_finite("series", series)?;
    if steps <= k {
        return Err(Error::NotEnoughSamples {
            what: "forecast pairs",
            needed: k.saturating_add(1),
            available: steps,
        });
    }
    let split = (steps - k) * dim;
    Ok((series[..split].to_vec(), series[k * dim..].to_vec()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hostile_pairs_are_typed_errors() {
        let r = forecast_pairs(&[1.0, 2.0, 3.0], 1, usize::MAX);
        assert!(matches!(
            r,
            Err(Error::NotEnoughSamples {
                needed: usize::MAX,
                available: 3,
                ..
            })
        ));
        let r = forecast_pairs(&[f64::NAN, 1.0, f64::INFINITY], 1, 1);
        assert!(matches!(
            r,
            Err(Error::NotFinite {
                what: "series",
                index: 0
            })
        ));
    }

    #[test]
    fn pairs_shift_rows_by_k() {
        let s: Vec<f64> = (0..10).map(f64::from).collect(); // 5 rows × 2
        let (u, y) = forecast_pairs(&s, 2, 3).unwrap();
        assert_eq!(u, vec![0.0, 1.0, 2.0, 3.0]);
        assert_eq!(y, vec![6.0, 7.0, 8.0, 9.0]);
        assert!(matches!(
            forecast_pairs(&s, 2, 5),
            Err(Error::NotEnoughSamples { .. })
        ));
        assert!(matches!(
            forecast_pairs(&s, 3, 1),
            Err(Error::DimensionMismatch { .. })
        ));
    }
}
