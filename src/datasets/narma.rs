//! NARMA system-identification benchmarks.

use crate::{Error, Result};
use rand::{Rng, RngExt};

/// A NARMA task: inputs u(t) ~ U(0, 0.5) and targets y(t+1) of the order-k system
///
/// `y(t+1) = a y(t) + b y(t) Σ_{i=0}^{k−1} y(t−i) + 1.5 u(t−k+1) u(t) + c`,
///
/// with y(t) = u(t) = 0 for t < 0 and y(0) = 0; (a, b, c) = (0.3, 0.05, 0.1) for k = 10
/// and (0.2, 0.004, 0.001) for k = 30 (Atiya & Parlos, 2000). `targets[t]` is y(t+1), the
/// value an ESN driven by u(0..=t) should output at step t.
///
/// ```
/// let task = resq::datasets::narma(10, 100, &mut resq::seeded_rng(0))?;
/// assert_eq!((task.inputs.len(), task.targets.len()), (100, 100));
/// assert_eq!(task.targets[0], 0.1); // y(1) = c
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Narma {
    /// u(0), …, u(T−1).
    pub inputs: Vec<f64>,
    /// y(1), …, y(T).
    pub targets: Vec<f64>,
}

/// A NARMA-`order` task of `steps` steps (order 10 or 30; see [`Narma`]). O(steps).
///
/// # Errors
/// [`Error::InvalidParameter`] (`order`) for another order; [`Error::NotFinite`] if the
/// system diverges (it can for unlucky inputs at order 30), with the step.
///
/// ```
/// let task = resq::datasets::narma(30, 200, &mut resq::seeded_rng(1))?;
/// assert!(task.inputs.iter().all(|&u| (0.0..0.5).contains(&u)));
/// assert!(resq::datasets::narma(20, 10, &mut resq::seeded_rng(1)).is_err());
/// # Ok::<(), resq::Error>(())
/// ```
pub fn narma<R: Rng + ?Sized>(order: usize, steps: usize, rng: &mut R) -> Result<Narma> {
    let (a, b, c) = match order {
        10 => (0.3, 0.05, 0.1),
        30 => (0.2, 0.004, 0.001),
        _ => {
            return Err(Error::InvalidParameter {
                name: "order",
                value: order.to_string(),
                expected: "10 or 30",
            });
        }
    };
    let inputs: Vec<f64> = (0..steps).map(|_| 0.5 * rng.random::<f64>()).collect();
    // y[t] for t = 0..=steps; the window sum is kept incrementally.
    let mut y = vec![0.0; steps + 1];
    let mut window = 0.0;
    for t in 0..steps {
        window += y[t];
        if t >= order {
            window -= y[t - order];
        }
        let delayed = if t + 1 >= order {
            inputs[t + 1 - order]
        } else {
            0.0
        };
        y[t + 1] = a * y[t] + b * y[t] * window + 1.5 * delayed * inputs[t] + c;
        if !y[t + 1].is_finite() {
            return Err(Error::NotFinite {
                what: "NARMA system (step)",
                index: t + 1,
            });
        }
    }
    y.remove(0);
    Ok(Narma { inputs, targets: y })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_steps_by_hand_and_a_direct_recomputation() {
        let task = narma(10, 400, &mut crate::seeded_rng(5)).unwrap();
        // y(1) = 0.1; y(2) = 0.3·0.1 + 0.05·0.1·0.1 + 0.1 = 0.1305.
        assert_eq!(task.targets[0], 0.1);
        assert!((task.targets[1] - 0.1305).abs() < 1e-15);
        // The definition summed directly (no running window).
        let u = &task.inputs;
        let mut y = vec![0.0f64; 401];
        for t in 0..400 {
            let sum: f64 = (0..10).filter(|&i| i <= t).map(|i| y[t - i]).sum();
            let delayed = if t >= 9 { u[t - 9] } else { 0.0 };
            y[t + 1] = 0.3 * y[t] + 0.05 * y[t] * sum + 1.5 * delayed * u[t] + 0.1;
        }
        for (t, (&got, &want)) in task.targets.iter().zip(&y[1..]).enumerate() {
            assert!((got - want).abs() < 1e-12, "t = {t}: {got} vs {want}");
        }
    }

    #[test]
    fn order_30_matches_a_direct_recomputation() {
        let task = narma(30, 300, &mut crate::seeded_rng(2)).unwrap();
        let u = &task.inputs;
        let mut y = vec![0.0f64; 301];
        for t in 0..300 {
            let sum: f64 = (0..30).filter(|&i| i <= t).map(|i| y[t - i]).sum();
            let delayed = if t >= 29 { u[t - 29] } else { 0.0 };
            y[t + 1] = 0.2 * y[t] + 0.004 * y[t] * sum + 1.5 * delayed * u[t] + 0.001;
        }
        for (got, want) in task.targets.iter().zip(&y[1..]) {
            assert!((got - want).abs() < 1e-12);
        }
    }
}
