//! The Mackey–Glass delay differential equation.

use crate::{Error, Result};
use rand::{Rng, RngExt};

/// Parameters of the Mackey–Glass series
/// `dx/dt = β x(t−τ) / (1 + x(t−τ)ⁿ) − γ x(t)`.
///
/// **Scheme.** Classical RK4 with step `dt = sample_step / substeps`; `τ / dt` must be a
/// whole number D, so the delayed value at a grid point is a stored sample, and at the
/// RK4 half-steps it is the mean of the two neighbouring stored samples (linear
/// interpolation, which makes the scheme second order in dt for the delayed term).
/// **History.** x(t) for t ∈ [−τ, 0] is `initial + history_jitter · (U(0,1) − ½)`, one
/// draw per grid point from the generator passed in (jitter 0 gives a constant history).
/// The series returned is x at t = (transient + k) · sample_step, k = 0, 1, ….
///
/// | field | default | meaning |
/// |---|---|---|
/// | `tau` | 17 | delay τ (chaotic above ≈ 16.8) |
/// | `beta`, `gamma`, `n` | 0.2, 0.1, 10 | the equation's constants |
/// | `sample_step` | 1 | time between returned samples |
/// | `substeps` | 10 | RK4 steps per sample |
/// | `initial`, `history_jitter` | 1.2, 0.2 | the seeded initial history |
/// | `transient` | 0 | samples integrated and dropped first |
///
/// ```
/// let p = resq::datasets::MackeyGlass::default();
/// assert_eq!((p.tau, p.n, p.sample_step, p.substeps), (17.0, 10.0, 1.0, 10));
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MackeyGlass {
    /// Delay τ > 0.
    pub tau: f64,
    /// Production rate β.
    pub beta: f64,
    /// Decay rate γ.
    pub gamma: f64,
    /// Exponent n.
    pub n: f64,
    /// Time between returned samples, > 0.
    pub sample_step: f64,
    /// RK4 steps per sample, ≥ 1.
    pub substeps: usize,
    /// Centre of the initial history.
    pub initial: f64,
    /// Width of the uniform jitter of the initial history, ≥ 0.
    pub history_jitter: f64,
    /// Samples integrated and dropped before the returned series.
    pub transient: usize,
}

impl Default for MackeyGlass {
    fn default() -> Self {
        MackeyGlass {
            tau: 17.0,
            beta: 0.2,
            gamma: 0.1,
            n: 10.0,
            sample_step: 1.0,
            substeps: 10,
            initial: 1.2,
            history_jitter: 0.2,
            transient: 0,
        }
    }
}

/// `len` samples of the Mackey–Glass series (see [`MackeyGlass`] for the scheme).
/// O((transient + len) · substeps) time, O(τ / dt + len) memory.
///
/// # Errors
/// [`Error::InvalidParameter`] for a non-positive or non-finite `tau`, `sample_step` or
/// `n`, `substeps = 0`, a negative jitter, or `τ / dt` not a whole number;
/// [`Error::TooLarge`] if the series or the delay ring (τ / dt + 1 values) cannot be
/// allocated; [`Error::NotFinite`] if the integration overflows.
///
/// ```
/// use resq::datasets::{MackeyGlass, mackey_glass};
/// let x = mackey_glass(&MackeyGlass { transient: 200, ..MackeyGlass::default() }, 500, &mut resq::seeded_rng(0))?;
/// assert_eq!(x.len(), 500);
/// assert!(x.iter().all(|&v| v > 0.1 && v < 1.6)); // the attractor's range
/// # Ok::<(), resq::Error>(())
/// ```
pub fn mackey_glass<R: Rng + ?Sized>(
    params: &MackeyGlass,
    len: usize,
    rng: &mut R,
) -> Result<Vec<f64>> {
    let invalid = |name, value: f64, expected| Error::InvalidParameter {
        name,
        value: value.to_string(),
        expected,
    };
    for (name, value) in [
        ("tau", params.tau),
        ("sample_step", params.sample_step),
        ("n", params.n),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(invalid(name, value, "finite and > 0"));
        }
    }
    if params.substeps == 0 {
        return Err(invalid("substeps", 0.0, ">= 1"));
    }
    if !(params.history_jitter.is_finite() && params.history_jitter >= 0.0) {
        return Err(invalid(
            "history_jitter",
            params.history_jitter,
            "finite and >= 0",
        ));
    }
    let dt = params.sample_step / params.substeps as f64;
    let delay = (params.tau / dt).round();
    if (delay * dt - params.tau).abs() > 1e-9 * params.tau || delay < 1.0 {
        return Err(invalid(
            "tau",
            params.tau,
            "a whole multiple (>= 1) of sample_step / substeps",
        ));
    }
    // The ring holds delay + 1 values: a τ / dt beyond any allocation is TooLarge.
    let ring_len = if delay < 1e30 {
        delay as u128 + 1
    } else {
        u128::MAX
    };
    let mut ring = crate::memory::try_with_capacity::<f64>("Mackey-Glass delay ring", ring_len)?;
    let delay = ring_len as usize - 1;
    let total = params
        .transient
        .checked_add(len)
        .and_then(|s| s.checked_mul(params.substeps))
        .ok_or_else(|| {
            invalid(
                "len",
                len as f64,
                "(transient + len) · substeps to fit in usize",
            )
        })?;
    // Ring of the last `delay + 1` grid values: x(t − τ), …, x(t).
    ring.extend(
        (0..=delay).map(|_| params.initial + params.history_jitter * (rng.random::<f64>() - 0.5)),
    );
    let mut head = delay; // index of x(t)
    let f = |x: f64, delayed: f64| {
        params.beta * delayed / (1.0 + delayed.powf(params.n)) - params.gamma * x
    };
    let mut out = crate::memory::try_with_capacity::<f64>("Mackey-Glass series", len as u128)?;
    for k in 1..=total {
        let oldest = (head + 1) % (delay + 1); // x(t − τ)
        let next_oldest = (head + 2) % (delay + 1); // x(t − τ + dt)
        let (d0, d1) = (ring[oldest], ring[next_oldest]);
        let d_half = 0.5 * (d0 + d1);
        let x = ring[head];
        let k1 = f(x, d0);
        let k2 = f(x + 0.5 * dt * k1, d_half);
        let k3 = f(x + 0.5 * dt * k2, d_half);
        let k4 = f(x + dt * k3, d1);
        let next = x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        if !next.is_finite() {
            return Err(Error::NotFinite {
                what: "Mackey-Glass integration (step)",
                index: k,
            });
        }
        head = oldest;
        ring[head] = next;
        if k % params.substeps == 0 && k / params.substeps > params.transient {
            out.push(next);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_history_matches_the_closed_form_for_the_first_delay() {
        // For t ≤ τ the delayed term is the constant history x0, so
        // x(t) = c/γ + (x0 − c/γ) e^{−γ t} with c = β x0 / (1 + x0ⁿ).
        let p = MackeyGlass {
            history_jitter: 0.0,
            ..MackeyGlass::default()
        };
        let x = mackey_glass(&p, 17, &mut crate::seeded_rng(0)).unwrap();
        let x0: f64 = 1.2;
        let c = 0.2 * x0 / (1.0 + x0.powi(10));
        for (k, &v) in x.iter().enumerate() {
            let t = (k + 1) as f64;
            let exact = c / 0.1 + (x0 - c / 0.1) * (-0.1 * t).exp();
            assert!((v - exact).abs() < 1e-10, "t = {t}: {v} vs {exact}");
        }
    }

    #[test]
    fn halving_the_step_changes_the_series_little_and_the_seed_fixes_it() {
        let coarse = MackeyGlass::default();
        let fine = MackeyGlass {
            substeps: 20,
            ..coarse.clone()
        };
        // Same history values on the coarse grid are not the same draws on the fine one,
        // so compare from a constant history.
        let (c, f) = (
            MackeyGlass {
                history_jitter: 0.0,
                ..coarse.clone()
            },
            MackeyGlass {
                history_jitter: 0.0,
                ..fine
            },
        );
        let a = mackey_glass(&c, 150, &mut crate::seeded_rng(0)).unwrap();
        let b = mackey_glass(&f, 150, &mut crate::seeded_rng(0)).unwrap();
        let worst = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-3 && worst > 0.0, "worst difference {worst}");
        let again = mackey_glass(&coarse, 50, &mut crate::seeded_rng(3)).unwrap();
        assert_eq!(
            again,
            mackey_glass(&coarse, 50, &mut crate::seeded_rng(3)).unwrap()
        );
        assert_ne!(
            again,
            mackey_glass(&coarse, 50, &mut crate::seeded_rng(4)).unwrap()
        );
    }

    #[test]
    fn sizes_beyond_any_allocation_are_too_large() {
        let rng = &mut crate::seeded_rng(0);
        let one_substep = MackeyGlass {
            substeps: 1,
            ..MackeyGlass::default()
        };
        let series = mackey_glass(&one_substep, 1 << 58, rng);
        assert!(matches!(
            series,
            Err(Error::TooLarge {
                what: "Mackey-Glass series",
                ..
            })
        ));
        // A delay of 10²⁵ steps: its ring of past values cannot exist.
        let long_delay = MackeyGlass {
            tau: 1e25,
            ..one_substep
        };
        let ring = mackey_glass(&long_delay, 10, rng);
        assert!(matches!(
            ring,
            Err(Error::TooLarge {
                what: "Mackey-Glass delay ring",
                ..
            })
        ));
    }

    #[test]
    fn bad_parameters_are_typed_errors() {
        let bad_tau = MackeyGlass {
            tau: 17.05,
            ..MackeyGlass::default()
        };
        assert!(matches!(
            mackey_glass(&bad_tau, 5, &mut crate::seeded_rng(0)),
            Err(Error::InvalidParameter { name: "tau", .. })
        ));
        let bad = MackeyGlass {
            substeps: 0,
            ..MackeyGlass::default()
        };
        assert!(mackey_glass(&bad, 5, &mut crate::seeded_rng(0)).is_err());
    }
}
