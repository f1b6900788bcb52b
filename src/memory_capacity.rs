//! Short-term memory capacity (Jaeger 2001): how much of its past input a reservoir's
//! state still holds, summed over delays.
//!
//! For an i.i.d. input `u(t)` and each delay k = 1..=K, a linear readout of the state
//! `x(t)` (which has seen `u(t)`) is trained to output `u(t − k)`;
//! `MC_k = corr²(ŷ_k(t), u(t − k))` on held-out steps and `MC = Σ_k MC_k`. For n units,
//! `MC ≤ n` (Jaeger 2001, Prop. 2), reached in the limit by linear reservoirs whose
//! Krylov vectors `Wʲ w_in` span ℝⁿ (Rodan & Tiňo 2011 for the simple cycle).
//!
//! ```
//! use resq::memory_capacity::{MemoryCapacityConfig, memory_capacity};
//! use resq::{Activation, ReservoirConfig, Topology};
//! let ring = ReservoirConfig {
//!     units: 20,
//!     inputs: 1,
//!     leak_rate: 1.0,
//!     activation: Activation::Identity,
//!     topology: Topology::SimpleCycle { weight: 0.95 },
//!     ..ReservoirConfig::paper()
//! }
//! .build(&mut resq::seeded_rng(0))?;
//! let mc = memory_capacity(&ring, &MemoryCapacityConfig { train: 2_000, test: 1_000, ..Default::default() })?;
//! assert!(mc.total <= 20.0 && mc.total > 15.0, "{}", mc.total);
//! assert_eq!(mc.per_delay.len(), 40); // K = 2n
//! # Ok::<(), resq::Error>(())
//! ```

use crate::error::check_len;
use crate::{Error, Reservoir, Result};
use faer::Mat;
use faer::linalg::solvers::SolveLstsq;
use rand::RngExt;

/// How [`memory_capacity`] estimates MC.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `max_delay` | `None` = 2n | ≥ 1 | K, the largest delay (MC_k of delays beyond 2n is estimation noise for any reservoir) |
/// | `washout` | 500 | ≥ 0 | steps run before any sample is used (at least K are always skipped, so every target exists) |
/// | `train` | 10 000 | > n | steps the readouts are fitted on |
/// | `test` | 5 000 | ≥ 2 | held-out steps MC_k is measured on |
/// | `ridge` | 1e-10 | ≥ 0, finite | penalty on the readout weights (not the intercept) |
/// | `amplitude` | 1.0 | > 0, finite | the input is uniform on `[−amplitude, amplitude]` |
/// | `seed` | 0 | any | seeds the input sequence |
///
/// ```
/// let config = resq::memory_capacity::MemoryCapacityConfig::default();
/// assert_eq!((config.train, config.test), (10_000, 5_000));
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct MemoryCapacityConfig {
    /// Largest delay K (`None`: twice the units).
    pub max_delay: Option<usize>,
    /// Steps discarded before the first sample.
    pub washout: usize,
    /// Training steps.
    pub train: usize,
    /// Held-out test steps.
    pub test: usize,
    /// Ridge penalty on the readout weights.
    pub ridge: f64,
    /// Half-width of the uniform input.
    pub amplitude: f64,
    /// Seed of the input sequence.
    pub seed: u64,
}

impl Default for MemoryCapacityConfig {
    fn default() -> Self {
        MemoryCapacityConfig {
            max_delay: None,
            washout: 500,
            train: 10_000,
            test: 5_000,
            ridge: 1e-10,
            amplitude: 1.0,
            seed: 0,
        }
    }
}

/// The estimate: one MC_k per delay and their sum.
///
/// ```
/// let mc = resq::memory_capacity::MemoryCapacity { per_delay: vec![1.0, 0.5], total: 1.5 };
/// assert_eq!(mc.per_delay.iter().sum::<f64>(), mc.total);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct MemoryCapacity {
    /// `per_delay[k − 1]` = MC_k, each in [0, 1].
    pub per_delay: Vec<f64>,
    /// Σ_k MC_k.
    pub total: f64,
}

/// The memory capacity of a one-input `reservoir`, estimated with `config`.
///
/// # Estimator
/// One input sequence `u ~ U(−a, a)` i.i.d. drives the reservoir from the zero state; the
/// first `max(washout, K)` steps are discarded, the next `train` steps fit all K readouts
/// at once (ordinary least squares with an intercept, by a QR factorization of the
/// state matrix — not the normal equations, whose squared condition number would cost
/// linear reservoirs most of their capacity), and MC_k is the squared correlation on the
/// following `test` steps.
///
/// # Bias
/// Out-of-sample correlations are biased low by the readout's estimation error (≈ n /
/// `train` of each MC_k) and, summed over K delays, high by ≈ K / `test` of noise. For
/// linear reservoirs the bias that dominates is numerical: states are near-collinear
/// (the Krylov vectors `Wʲ w_in` decay like ρʲ), so the delays whose share of the state
/// falls below rounding are lost and the naive estimate falls below n (Ballarin, Grigoryeva
/// & Ortega 2023, arXiv:2305.01457). The QR fit and a tiny ridge keep that loss small for
/// ρ ≲ 0.95 at n = 100; it grows as ρ → 1 and with n.
///
/// Cost: O((washout + train + test) · (step + n K)) plus the QR, O(train · n²).
///
/// # Errors
/// [`Error::DimensionMismatch`] if the reservoir has more than one input;
/// [`Error::OutOfRange`] from [`Reservoir::run`] if the states leave the range the
/// product can handle (a linear reservoir with ρ(W) > 1 diverges);
/// [`Error::InvalidParameter`] naming the first bad field of `config` (`train` must
/// exceed the units so that the fit is determined; `train` also if the steps overflow);
/// [`Error::TooLarge`] if the input, states and least-squares system cannot be
/// allocated; [`Error::NotFinite`] (index = delay − 1) if the fit is singular (ridge 0
/// and states that do not depend on the input) or its sums overflow.
///
/// ```
/// use resq::memory_capacity::{MemoryCapacityConfig, memory_capacity};
/// let r = resq::ReservoirConfig { units: 30, inputs: 2, ..resq::ReservoirConfig::paper() }
///     .build(&mut resq::seeded_rng(0))?;
/// assert!(memory_capacity(&r, &MemoryCapacityConfig::default()).is_err()); // 2 inputs
/// # Ok::<(), resq::Error>(())
/// ```
pub fn memory_capacity(
    reservoir: &Reservoir,
    config: &MemoryCapacityConfig,
) -> Result<MemoryCapacity> {
    check_len("reservoir inputs", 1, reservoir.inputs())?;
    let n = reservoir.units();
    let delays = config.max_delay.unwrap_or(2 * n);
    validate(config, n, delays)?;
    let skip = config.washout.max(delays);
    let steps = skip
        .checked_add(config.train)
        .and_then(|s| s.checked_add(config.test))
        .ok_or(Error::InvalidParameter {
            name: "train",
            value: format!("{} + {} + {}", skip, config.train, config.test),
            expected: "max(washout, delays) + train + test to fit in usize",
        })?;
    // The input, its states, the design matrix and the targets, asked for at once.
    let rows = config
        .train
        .saturating_add(if config.ridge > 0.0 { n } else { 0 });
    let values = [(steps, 1), (steps, n), (rows, n + 1), (rows, delays)]
        .iter()
        .fold(0u128, |sum, &(a, b)| {
            sum.saturating_add(crate::memory::product(a, b))
        });
    crate::memory::check_obtainable("memory capacity", values.saturating_mul(8))?;
    let mut rng = crate::seeded_rng(config.seed);
    let a = config.amplitude;
    let mut input =
        crate::memory::try_with_capacity::<f64>("memory-capacity input", steps as u128)?;
    input.extend((0..steps).map(|_| a * (2.0 * rng.random::<f64>() - 1.0)));
    // A diverging (linear, ρ > 1) reservoir is an error of the run: no estimate.
    let states = reservoir.run(&input)?;
    let state = |t: usize| &states[t * n..(t + 1) * n];

    // [states, 1] over the training steps, with √ridge·I rows below (no penalty on the
    // intercept column); targets u(t − k) in the columns.
    let (train, penalty) = (config.train, config.ridge.sqrt());
    let design = Mat::<f64>::from_fn(rows, n + 1, |i, j| match (i < train, j < n) {
        (true, true) => state(skip + i)[j],
        (true, false) => 1.0,
        (false, true) if i - train == j => penalty,
        (false, _) => 0.0,
    });
    let targets = Mat::<f64>::from_fn(rows, delays, |i, k| {
        if i < train {
            input[skip + i - (k + 1)]
        } else {
            0.0
        }
    });
    let weights = design.qr().solve_lstsq(&targets);

    let test_start = skip + train;
    let mut per_delay = Vec::with_capacity(delays);
    let mut predicted = vec![0.0; config.test];
    for k in 0..delays {
        for (i, p) in predicted.iter_mut().enumerate() {
            let x = state(test_start + i);
            *p = weights[(n, k)] + (0..n).map(|j| weights[(j, k)] * x[j]).sum::<f64>();
        }
        let target = &input[test_start - (k + 1)..test_start - (k + 1) + config.test];
        // A singular fit (ridge 0 and states that ignore the input) or sums that overflow
        // give NaN here: an error, not a capacity.
        let r2 = squared_correlation(&predicted, target).ok_or(Error::NotFinite {
            what: "memory-capacity fit (singular or overflowing least squares; index = the delay − 1: try ridge > 0)",
            index: k,
        })?;
        per_delay.push(r2);
    }
    let total = per_delay.iter().sum();
    Ok(MemoryCapacity { per_delay, total })
}

fn validate(config: &MemoryCapacityConfig, units: usize, delays: usize) -> Result<()> {
    let invalid = |name, value: String, expected| {
        Err(Error::InvalidParameter {
            name,
            value,
            expected,
        })
    };
    if delays == 0 {
        return invalid("max_delay", "0".into(), ">= 1");
    }
    if config.train <= units {
        return invalid(
            "train",
            config.train.to_string(),
            "more steps than reservoir units",
        );
    }
    if config.test < 2 {
        return invalid("test", config.test.to_string(), ">= 2");
    }
    if !(config.ridge.is_finite() && config.ridge >= 0.0) {
        return invalid("ridge", config.ridge.to_string(), "finite and >= 0");
    }
    if !(config.amplitude.is_finite() && config.amplitude > 0.0) {
        return invalid("amplitude", config.amplitude.to_string(), "finite and > 0");
    }
    Ok(())
}

/// corr²(a, b); 0 when either is constant; `None` if a value or a sum is not finite.
///
/// Each series' deviations are scaled by a power of two (exact) that brings the largest
/// near 1 before they are multiplied: corr² does not depend on scale, but unscaled
/// products of tiny deviations underflow (a 1e-170 input's capacity came out 0) and of
/// huge ones overflow.
fn squared_correlation(a: &[f64], b: &[f64]) -> Option<f64> {
    let len = a.len() as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / len, b.iter().sum::<f64>() / len);
    if !(ma.is_finite() && mb.is_finite()) {
        return None;
    }
    let (Some(scale_a), Some(scale_b)) = (unit_scale(a, ma), unit_scale(b, mb)) else {
        return Some(0.0); // a constant series
    };
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (&x, &y) in a.iter().zip(b) {
        let (dx, dy) = ((x - ma) * scale_a, (y - mb) * scale_b);
        sab += dx * dy;
        saa += dx * dx;
        sbb += dy * dy;
    }
    if !(sab.is_finite() && saa.is_finite() && sbb.is_finite()) {
        return None;
    }
    // The scaling is exact, so this is bit for bit the unscaled formula wherever that
    // neither under- nor overflows.
    let r2 = sab * sab / (saa * sbb);
    r2.is_finite().then(|| r2.min(1.0))
}

/// [`power_of_two_towards_one`](crate::scale::power_of_two_towards_one) of the largest
/// deviation from `mean`, or `None` if every deviation is 0. A non-finite deviation gets
/// 1: the caller's sums report it.
fn unit_scale(values: &[f64], mean: f64) -> Option<f64> {
    let largest = values.iter().fold(0.0f64, |m, &v| m.max((v - mean).abs()));
    if largest == 0.0 {
        return None;
    }
    Some(if largest.is_finite() {
        crate::scale::power_of_two_towards_one(largest)
    } else {
        1.0
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Activation, ReservoirConfig, Topology};

    fn reservoir(units: usize, activation: Activation, topology: Topology) -> Reservoir {
        ReservoirConfig {
            units,
            inputs: 1,
            leak_rate: 1.0,
            activation,
            topology,
            input_weights: crate::init::WeightDistribution::Discrete {
                values: vec![-0.5, 0.5],
                probabilities: vec![0.5, 0.5],
            },
            ..ReservoirConfig::paper()
        }
        .build(&mut crate::seeded_rng(4))
        .unwrap()
    }

    fn quick() -> MemoryCapacityConfig {
        MemoryCapacityConfig {
            train: 4_000,
            test: 2_000,
            ..Default::default()
        }
    }

    #[test]
    fn hostile_configs_are_typed_errors() {
        let r = reservoir(20, Activation::Tanh, Topology::RandomSparse);
        let base = MemoryCapacityConfig {
            train: 500,
            test: 200,
            washout: 50,
            ..Default::default()
        };
        let huge_delays = MemoryCapacityConfig {
            max_delay: Some(1 << 40),
            ..base.clone()
        };
        assert!(matches!(
            memory_capacity(&r, &huge_delays),
            Err(Error::TooLarge { .. })
        ));
        let huge_train = MemoryCapacityConfig {
            train: 1 << 40,
            ..base.clone()
        };
        assert!(matches!(
            memory_capacity(&r, &huge_train),
            Err(Error::TooLarge { .. })
        ));
        for overflowing in [
            MemoryCapacityConfig {
                test: usize::MAX,
                ..base.clone()
            },
            MemoryCapacityConfig {
                washout: usize::MAX,
                ..base.clone()
            },
            MemoryCapacityConfig {
                max_delay: Some(usize::MAX),
                ..base.clone()
            },
        ] {
            let result = memory_capacity(&r, &overflowing);
            assert!(
                matches!(result, Err(Error::InvalidParameter { name: "train", .. })),
                "{result:?}"
            );
        }
    }

    #[test]
    fn the_capacity_of_a_linear_reservoir_does_not_depend_on_the_amplitude() {
        // Zero bias, f64 product: the states are linear in the input, so every amplitude
        // must give the capacity of amplitude 1 (up to the rounding of the scaled input).
        let r = ReservoirConfig {
            units: 20,
            inputs: 1,
            leak_rate: 1.0,
            activation: Activation::Identity,
            topology: Topology::SimpleCycle { weight: 0.95 },
            bias: crate::init::WeightDistribution::Uniform {
                low: 0.0,
                high: 0.0,
            },
            precision: crate::reservoir::ProductPrecision::F64,
            ..ReservoirConfig::paper()
        }
        .build(&mut crate::seeded_rng(0))
        .unwrap();
        let at = |amplitude| {
            let config = MemoryCapacityConfig {
                amplitude,
                ridge: 0.0,
                train: 2_000,
                test: 1_000,
                ..MemoryCapacityConfig::default()
            };
            memory_capacity(&r, &config).unwrap().total
        };
        let reference = at(1.0);
        assert!(reference > 15.0, "{reference}");
        for amplitude in [1e-80, 1e-100, 1e-170, 1e-250, 1e100] {
            let total = at(amplitude);
            assert!(
                (total - reference).abs() < 1e-6 * reference,
                "{amplitude:e}: {total} vs {reference}"
            );
        }
    }

    #[test]
    fn squared_correlations_of_tiny_and_huge_series_are_their_shapes() {
        let a = [0.3, -1.2, 0.7, 2.0, -0.4];
        let b = [0.1, -0.9, 1.1, 1.5, 0.2];
        let reference = squared_correlation(&a, &b).unwrap();
        for (sa, sb) in [
            (1e-170, 1.0),
            (1e-300, 1e-300),
            (1e-320, 1e150),
            (1e300, 1e-200),
        ] {
            let (x, y): (Vec<f64>, Vec<f64>) =
                a.iter().zip(&b).map(|(p, q)| (p * sa, q * sb)).unzip();
            let r2 = squared_correlation(&x, &y).unwrap_or_else(|| panic!("{sa:e} {sb:e}"));
            // 1e-320 is subnormal: its scaled values keep about 10 bits.
            let tolerance = if sa < 1e-307 { 1e-2 } else { 1e-12 };
            assert!(
                (r2 - reference).abs() < tolerance,
                "{sa:e}, {sb:e}: {r2} vs {reference}"
            );
        }
        assert_eq!(squared_correlation(&[0.1; 4], &b[..4]), Some(0.0));
    }

    #[test]
    fn a_singular_fit_is_an_error_not_a_full_capacity() {
        // No input reaches the units: the states forget it, and with ridge 0 the fit is
        // singular. It used to score corr² = NaN.min(1) = 1 for every delay.
        let deaf = ReservoirConfig {
            units: 20,
            inputs: 1,
            input_weights: crate::init::WeightDistribution::Discrete {
                values: vec![0.0],
                probabilities: vec![1.0],
            },
            ..ReservoirConfig::paper()
        }
        .build(&mut crate::seeded_rng(4))
        .unwrap();
        let config = MemoryCapacityConfig {
            train: 500,
            test: 200,
            washout: 50,
            ridge: 0.0,
            max_delay: Some(5),
            ..Default::default()
        };
        let result = memory_capacity(&deaf, &config);
        assert!(
            matches!(result, Err(Error::NotFinite { index: 0, .. })),
            "{result:?}"
        );
        // With a ridge the same reservoir has (almost) no capacity, as it should.
        let ridged = MemoryCapacityConfig {
            ridge: 1e-6,
            ..config
        };
        let mc = memory_capacity(&deaf, &ridged).unwrap();
        assert!(mc.total < 0.1, "{}", mc.total);
    }

    #[test]
    fn one_linear_unit_has_the_closed_form_capacity() {
        // x(t) = r x(t−1) + v u(t): corr²(x(t), u(t−k)) = r^(2k) (1 − r²), Σ_k≥1 = r².
        let r = 0.8;
        let unit = reservoir(1, Activation::Identity, Topology::SimpleCycle { weight: r });
        let config = MemoryCapacityConfig {
            train: 20_000,
            test: 20_000,
            max_delay: Some(30),
            ..Default::default()
        };
        let mc = memory_capacity(&unit, &config).unwrap();
        for (k, &m) in mc.per_delay.iter().take(5).enumerate() {
            let exact = r.powi(2 * (k as i32 + 1)) * (1.0 - r * r);
            assert!(
                (m - exact).abs() < 0.02,
                "MC_{} = {m}, exact {exact}",
                k + 1
            );
        }
        assert!((mc.total - r * r).abs() < 0.03, "{}", mc.total);
    }

    #[test]
    fn capacity_is_at_most_the_units_and_a_linear_cycle_comes_close() {
        let n = 40;
        let cycle = reservoir(
            n,
            Activation::Identity,
            Topology::SimpleCycle { weight: 0.9 },
        );
        let random_tanh = reservoir(n, Activation::Tanh, Topology::RandomSparse);
        let cycle_mc = memory_capacity(&cycle, &quick()).unwrap();
        let tanh_mc = memory_capacity(&random_tanh, &quick()).unwrap();
        for mc in [&cycle_mc, &tanh_mc] {
            assert!(mc.total <= n as f64, "{}", mc.total);
            assert!(mc.per_delay.iter().all(|&m| (0.0..=1.0).contains(&m)));
        }
        assert!(cycle_mc.total > 0.9 * n as f64, "{}", cycle_mc.total);
        // The nonlinear random reservoir forgets faster (a control for the estimator).
        assert!(tanh_mc.total < cycle_mc.total - 5.0, "{}", tanh_mc.total);
    }

    #[test]
    fn a_diverging_reservoir_is_an_error_not_a_capacity() {
        let unstable = reservoir(
            5,
            Activation::Identity,
            Topology::SimpleCycle { weight: 1.5 },
        );
        match memory_capacity(&unstable, &quick()) {
            Err(Error::OutOfRange { what, .. }) => assert!(what.starts_with("states"), "{what}"),
            other => panic!("expected the run's divergence error, got {other:?}"),
        }
    }

    #[test]
    fn bad_configs_are_typed_errors() {
        let r = reservoir(10, Activation::Tanh, Topology::RandomSparse);
        for (config, name) in [
            (
                MemoryCapacityConfig {
                    train: 10,
                    ..quick()
                },
                "train",
            ),
            (
                MemoryCapacityConfig {
                    max_delay: Some(0),
                    ..quick()
                },
                "max_delay",
            ),
            (
                MemoryCapacityConfig {
                    ridge: -1.0,
                    ..quick()
                },
                "ridge",
            ),
            (
                MemoryCapacityConfig {
                    amplitude: 0.0,
                    ..quick()
                },
                "amplitude",
            ),
        ] {
            assert!(matches!(
                memory_capacity(&r, &config),
                Err(Error::InvalidParameter { name: got, .. }) if got == name
            ));
        }
    }
}
