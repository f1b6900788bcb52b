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
/// [`Error::InvalidParameter`] (`order`) for another order; [`Error::TooLarge`] if
/// `steps` values cannot be allocated; [`Error::NotFinite`] (what =
/// `"NARMA system (diverges from step)"`) if the system diverges for these inputs, with
/// the first step from which it provably does: once the last `order` values all exceed
/// (1 − a)/(b · order) (1.4 at order 10), every later value exceeds the one before and the
/// series grows without bound. NARMA-10 does this for unlucky inputs: 12 of 2 000 seeds at
/// 1 000 steps, 51 at 5 000, 196 at 20 000; NARMA-30 for none of 2 000 at 5 000 steps.
/// Draw the inputs again (another seed) then.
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
    let mut inputs = crate::memory::try_with_capacity::<f64>("NARMA inputs", steps as u128)?;
    inputs.extend((0..steps).map(|_| 0.5 * rng.random::<f64>()));
    // y[t] for t = 0..=steps; the window sum is kept incrementally.
    let mut y = crate::memory::try_filled("NARMA targets", steps as u128 + 1, 0.0)?;
    let mut window = 0.0;
    // With the last `order` values all above this, a + b·Σ > 1 and y only grows.
    let runaway = (1.0 - a) / (b * order as f64);
    let mut above = 0usize;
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
        above = if y[t + 1] > runaway { above + 1 } else { 0 };
        // (The finiteness check is a backstop: a runaway is counted before it overflows.)
        if above >= order || !y[t + 1].is_finite() {
            return Err(Error::NotFinite {
                what: "NARMA system (diverges from step)",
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

    /// The recurrence run without any check, to overflow or to the end.
    fn unchecked(order: usize, (a, b, c): (f64, f64, f64), u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0f64; u.len() + 1];
        for t in 0..u.len() {
            let sum: f64 = (0..order).filter(|&i| i <= t).map(|i| y[t - i]).sum();
            let delayed = if t + 1 >= order {
                u[t + 1 - order]
            } else {
                0.0
            };
            y[t + 1] = a * y[t] + b * y[t] * sum + 1.5 * delayed * u[t] + c;
        }
        y
    }

    #[test]
    fn divergence_is_reported_from_the_step_it_becomes_certain() {
        // Seed 2 of a 5 000-step NARMA-10 diverges (found by scanning seeds).
        let (steps, coefficients) = (5000, (0.3, 0.05, 0.1));
        let err = narma(10, steps, &mut crate::seeded_rng(2)).unwrap_err();
        let Error::NotFinite { index, .. } = err else {
            panic!("{err:?}")
        };
        // The same inputs, drawn as `narma` draws them.
        let mut rng = crate::seeded_rng(2);
        let u: Vec<f64> = (0..steps).map(|_| 0.5 * rng.random::<f64>()).collect();
        let y = unchecked(10, coefficients, &u);
        // At the reported step the last 10 values all exceed 1.4, and never before.
        let window_above = |t: usize| y[t - 9..=t].iter().all(|&v| v > 1.4);
        assert!(window_above(index));
        assert!((10..index).all(|t| !window_above(t)));
        // From there the values only grow, to overflow.
        let overflow = y.iter().position(|v| !v.is_finite()).expect("it overflows");
        assert!(index < overflow, "{index} vs {overflow}");
        assert!(y[index..overflow].windows(2).all(|w| w[1] > w[0]));
    }

    #[test]
    fn a_series_that_ends_while_running_away_is_rejected_too() {
        // Seed 483's 1 000 steps are all finite, but the last ten exceed 1.4: the system
        // has left its bounded regime for good (found by scanning seeds).
        let err = narma(10, 1000, &mut crate::seeded_rng(483)).unwrap_err();
        assert!(
            matches!(err, Error::NotFinite { index: 999, .. }),
            "{err:?}"
        );
        let mut rng = crate::seeded_rng(483);
        let u: Vec<f64> = (0..1000).map(|_| 0.5 * rng.random::<f64>()).collect();
        let y = unchecked(10, (0.3, 0.05, 0.1), &u);
        assert!(y.iter().all(|v| v.is_finite()));
        assert!(y[990..=999].iter().all(|&v| v > 1.4));
    }

    #[test]
    fn series_that_stay_bounded_are_unchanged_by_the_check() {
        let mut bounded = 0;
        for seed in 0..40 {
            let Ok(task) = narma(10, 2000, &mut crate::seeded_rng(seed)) else {
                continue;
            };
            bounded += 1;
            let y = unchecked(10, (0.3, 0.05, 0.1), &task.inputs);
            for (got, want) in task.targets.iter().zip(&y[1..]) {
                assert!((got - want).abs() < 1e-12);
            }
        }
        assert!(bounded >= 35, "{bounded} of 40");
    }

    #[test]
    fn lengths_beyond_any_allocation_are_too_large() {
        for steps in [usize::MAX, 1 << 60] {
            let r = narma(10, steps, &mut crate::seeded_rng(0));
            assert!(matches!(r, Err(Error::TooLarge { .. })), "{r:?}");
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
