//! [`Lms`]: least mean squares (stochastic gradient) and its normalized variant.

use super::rls::split_weights;
use super::trainer::{Trainer, augment, check_range};
use super::{FitDiagnostics, Readout, SolverUsed, augmented_dim, check_sizes};
use crate::{Error, Result};

/// Hyperparameters of [`Lms`].
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `learning_rate` | 0.5 | finite, > 0; < 2 when normalized | μ, the step size |
/// | `normalized` | `true` | bool | NLMS: the step is divided by ‖x‖² (scale-free, stable for μ ∈ (0, 2)) |
/// | `fit_intercept` | `true` | bool | whether to learn `b_out` (as the weight of a constant input 1) |
///
/// ```
/// let config = resq::readout::LmsConfig { learning_rate: 0.1, ..Default::default() };
/// assert!(config.validate().is_ok());
/// assert!(resq::readout::LmsConfig { learning_rate: 2.0, ..config }.validate().is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct LmsConfig {
    /// Step size μ.
    pub learning_rate: f64,
    /// Normalized LMS (step / ‖x‖²).
    pub normalized: bool,
    /// Whether to fit an intercept.
    pub fit_intercept: bool,
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(LmsConfig, "lms config");

impl Default for LmsConfig {
    /// Normalized, μ = 0.5, intercept.
    ///
    /// ```
    /// assert!(resq::readout::LmsConfig::default().normalized);
    /// ```
    fn default() -> Self {
        LmsConfig {
            learning_rate: 0.5,
            normalized: true,
            fit_intercept: true,
        }
    }
}

impl LmsConfig {
    /// Checks the ranges of the table on [`LmsConfig`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `learning_rate`.
    ///
    /// ```
    /// let plain = resq::readout::LmsConfig { learning_rate: 5.0, normalized: false, fit_intercept: true };
    /// assert!(plain.validate().is_ok()); // plain LMS: stability depends on the data's scale
    /// ```
    pub fn validate(&self) -> Result<()> {
        if self.normalized {
            check_range(
                "learning_rate",
                self.learning_rate,
                0.0,
                2.0,
                true,
                "in (0, 2) for normalized LMS",
            )
        } else {
            check_range(
                "learning_rate",
                self.learning_rate,
                0.0,
                f64::INFINITY,
                true,
                "finite and > 0",
            )
        }
    }
}

/// Least mean squares (Widrow & Hoff 1960): one stochastic-gradient step on the squared
/// error per sample, `W += μ (y − W x) xᵀ`, or with `normalized`,
/// `W += μ (y − W x) xᵀ / ‖x‖²` (NLMS; Haykin, *Adaptive Filter Theory*, ch. 6).
/// O(n · outputs) per sample, no allocation, no matrix state — the cheapest online
/// readout, at the price of a convergence rate set by the conditioning of the inputs.
///
/// Plain LMS diverges when μ exceeds 2 / λ_max(E[x xᵀ]); the update that would make a
/// weight non-finite is refused with [`Error::NotFinite`] (naming `"LMS weights"`),
/// checked before any weight changes; so is a sample whose ‖x‖² overflows (index = the
/// samples trained so far). A sample with x = 0 (and no intercept) is a no-op.
///
/// ```
/// use resq::readout::{Lms, LmsConfig, Trainer};
/// let mut lms = Lms::new(1, 1, LmsConfig::default())?;
/// for t in 0..3_000 {
///     let x = (t % 10) as f64 / 10.0;
///     lms.train(&[x], &[3.0 * x - 1.0])?;
/// }
/// let readout = lms.readout()?;
/// assert!((readout.predict_scalar(&[0.5])? - 0.5).abs() < 1e-6);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
pub struct Lms {
    config: LmsConfig,
    n_features: usize,
    n_outputs: usize,
    dim: usize,
    /// Weights, n_outputs × dim row-major (the intercept last).
    w: Vec<f64>,
    /// Augmented input (scratch).
    x: Vec<f64>,
    /// Per-output step (scratch).
    steps: Vec<f64>,
    samples: u64,
}

impl Lms {
    /// A learner for `n_features` inputs and `n_outputs` targets, starting at W = 0.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a zero size or an invalid `config`;
    /// [`Error::TooLarge`] if the weights (outputs × (n_features + 1)) cannot be allocated.
    ///
    /// ```
    /// assert!(resq::readout::Lms::new(1, 0, Default::default()).is_err());
    /// ```
    pub fn new(n_features: usize, n_outputs: usize, config: LmsConfig) -> Result<Self> {
        config.validate()?;
        check_sizes(n_features, n_outputs)?;
        use crate::memory::{check_obtainable, product, try_filled};
        let dim = augmented_dim(n_features, config.fit_intercept)?;
        let values = product(n_outputs, dim)
            .saturating_add(dim as u128)
            .saturating_add(n_outputs as u128);
        check_obtainable("LMS state", values.saturating_mul(8))?;
        Ok(Lms {
            config,
            n_features,
            n_outputs,
            dim,
            w: try_filled("LMS weights", product(n_outputs, dim), 0.0)?,
            x: try_filled("LMS state", dim as u128, 0.0)?,
            steps: try_filled("LMS state", n_outputs as u128, 0.0)?,
            samples: 0,
        })
    }

    /// The configuration.
    ///
    /// ```
    /// let lms = resq::readout::Lms::new(1, 1, Default::default())?;
    /// assert_eq!(lms.config().learning_rate, 0.5);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn config(&self) -> &LmsConfig {
        &self.config
    }
}

impl Trainer for Lms {
    fn n_features(&self) -> usize {
        self.n_features
    }
    fn n_outputs(&self) -> usize {
        self.n_outputs
    }
    fn samples(&self) -> u64 {
        self.samples
    }

    /// One (N)LMS step: O(n · outputs), no allocation.
    fn train(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        augment(&mut self.x, x, y, self.n_outputs, self.config.fit_intercept)?;
        let norm: f64 = self.x.iter().map(|v| v * v).sum();
        // NLMS is scale-free, but for tiny x (1e-160) ‖x‖² underflows and μ/‖x‖²
        // overflows although the step μ e x/‖x‖² is finite: there x/‖x‖² is computed as
        // (x·s)·s/‖x·s‖², s a power of two that brings max |x| near 1. Any other x takes
        // the plain formula, bit for bit; an overflowing ‖x‖² stays an error below.
        let mut rescale = None;
        if norm < f64::MIN_POSITIVE {
            let largest = self.x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if largest == 0.0 {
                self.samples += 1;
                return Ok(());
            }
            if self.config.normalized {
                rescale = Some(crate::scale::power_of_two_towards_one(largest));
            }
        }
        let norm = match rescale {
            Some(s) => self.x.iter().map(|v| (v * s) * (v * s)).sum(),
            None => norm,
        };
        if !norm.is_finite() {
            // (Finite features whose squares overflow: NLMS would take a zero step and
            // learn nothing, plain LMS would diverge.)
            return Err(Error::NotFinite {
                what: "LMS sample (‖x‖² overflows: rescale the features)",
                index: self.samples as usize,
            });
        }
        let rate = if self.config.normalized {
            self.config.learning_rate / norm
        } else {
            self.config.learning_rate
        };
        for ((step, w), &target) in self
            .steps
            .iter_mut()
            .zip(self.w.chunks_exact(self.dim))
            .zip(y)
        {
            let predicted: f64 = w.iter().zip(&self.x).map(|(a, b)| a * b).sum();
            *step = rate * (target - predicted);
        }
        if let Some(s) = rescale {
            // x/‖x‖² = (x·s)·s/‖x·s‖²: x becomes x·s (scratch), the second s joins the steps.
            self.x.iter_mut().for_each(|v| *v *= s);
            self.steps.iter_mut().for_each(|step| *step *= s);
        }
        // Divergence check before any weight moves.
        let next = |o: usize, j: usize| self.w[o * self.dim + j] + self.steps[o] * self.x[j];
        for o in 0..self.n_outputs {
            if let Some(j) = (0..self.dim).find(|&j| !next(o, j).is_finite()) {
                return Err(Error::NotFinite {
                    what: "LMS weights",
                    index: o * self.dim + j,
                });
            }
        }
        for (w, &step) in self.w.chunks_exact_mut(self.dim).zip(&self.steps) {
            for (wj, &xj) in w.iter_mut().zip(&self.x) {
                *wj += step * xj;
            }
        }
        self.samples += 1;
        Ok(())
    }

    /// The current weights, O(n · outputs).
    /// Its diagnostics: the samples (each of weight 1), [`SolverUsed::Lms`].
    fn readout(&self) -> Result<Readout> {
        let diagnostics =
            FitDiagnostics::online(self.samples, self.samples as f64, SolverUsed::Lms);
        split_weights(&self.w, self.n_features, self.dim, diagnostics)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::RngExt;

    #[test]
    fn normalized_lms_converges_on_a_well_conditioned_problem() {
        // Independent uniform features: E[x xᵀ] = I/3, condition number 1.
        let (n, m, rows) = (8, 2, 4_000);
        let mut rng = crate::seeded_rng(5);
        let truth: Vec<f64> = (0..n * m)
            .map(|_| rng.random::<f64>() * 4.0 - 2.0)
            .collect();
        let mut lms = Lms::new(
            n,
            m,
            LmsConfig {
                fit_intercept: false,
                ..LmsConfig::default()
            },
        )
        .unwrap();
        for _ in 0..rows {
            let x: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
            let y: Vec<f64> = truth
                .chunks_exact(n)
                .map(|w| w.iter().zip(&x).map(|(a, b)| a * b).sum())
                .collect();
            lms.train(&x, &y).unwrap();
        }
        let readout = lms.readout().unwrap();
        for (w, t) in readout.weights().iter().zip(&truth) {
            assert!((w - t).abs() < 1e-8, "{w} vs {t}");
        }
    }

    #[test]
    fn a_normalized_step_is_scale_free_even_where_the_squared_norm_underflows() {
        let step = |x: &[f64], y: f64| {
            let config = LmsConfig {
                fit_intercept: false,
                ..LmsConfig::default()
            };
            let mut lms = Lms::new(2, 1, config).unwrap();
            lms.train(x, &[y]).unwrap();
            lms.readout().unwrap().weights().to_vec()
        };
        // By hand: μ y x / ‖x‖² = 0.5 · 5 · [3, 4] / 25.
        let by_hand = step(&[3.0, 4.0], 5.0);
        assert!((by_hand[0] - 0.3).abs() < 1e-15 && (by_hand[1] - 0.4).abs() < 1e-15);
        let reference = step(&[0.3, -0.7], 2.0);
        // ‖x‖² is subnormal (2^-515) or underflows to 0 (1e-160, 1e-170).
        for c in [2f64.powi(-515), 1e-160, 1e-170] {
            let w = step(&[0.3 * c, -0.7 * c], 2.0);
            for (a, b) in w.iter().zip(&reference) {
                assert!((a * c / b - 1.0).abs() < 1e-14, "c = {c:e}: {w:?}");
            }
        }
    }

    #[test]
    fn plain_lms_converges_below_its_stability_limit_and_refuses_to_diverge() {
        // One feature x ∈ {1, 2}: E[x²] = 2.5, stable for μ < 0.8.
        let run = |mu: f64| {
            let config = LmsConfig {
                learning_rate: mu,
                normalized: false,
                fit_intercept: false,
            };
            let mut lms = Lms::new(1, 1, config).unwrap();
            for t in 0..20_000 {
                let x = 1.0 + (t % 2) as f64;
                lms.train(&[x], &[-0.75 * x])?;
            }
            lms.readout()
        };
        let stable = run(0.1).unwrap();
        assert!((stable.weights()[0] + 0.75).abs() < 1e-12);
        assert!(matches!(
            run(1.5),
            Err(Error::NotFinite {
                what: "LMS weights",
                ..
            })
        ));
    }

    #[test]
    fn bad_config_is_rejected() {
        for (mu, normalized) in [(0.0, true), (2.0, true), (-1.0, false), (f64::NAN, false)] {
            let config = LmsConfig {
                learning_rate: mu,
                normalized,
                fit_intercept: true,
            };
            assert!(matches!(
                Lms::new(1, 1, config),
                Err(Error::InvalidParameter {
                    name: "learning_rate",
                    ..
                })
            ));
        }
    }
}
