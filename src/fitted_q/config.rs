//! The agent's configuration: [`FittedQConfig`] and [`ActionEncoding`].

use super::{AbsorbingReward, Critic, EpsilonSchedule, RewardExtension, WindowEviction};
use crate::{ActionMask, Error, ReservoirConfig, Result, Ridge, Solver};

/// How discrete actions enter the reservoir as inputs.
///
/// ```
/// use resq::ActionEncoding;
/// let paper = ActionEncoding::paper();
/// assert_eq!((paper.num_actions(), paper.width()), (3, 1));
/// let mut row = [0.0; 3];
/// ActionEncoding::OneHot(3).write(2, &mut row);
/// assert_eq!(row, [0.0, 0.0, 1.0]);
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum ActionEncoding {
    /// One input; action `a` sets it to `values[a]` (the paper: −1, 0, +1 for left,
    /// forward, right).
    Scalar(Vec<f64>),
    /// One input per action, 1 for the chosen one and 0 for the others.
    OneHot(usize),
}

impl ActionEncoding {
    /// The paper's encoding: three actions as the scalar values −1, 0, +1.
    ///
    /// ```
    /// assert_eq!(resq::ActionEncoding::paper(), resq::ActionEncoding::Scalar(vec![-1.0, 0.0, 1.0]));
    /// ```
    pub fn paper() -> Self {
        ActionEncoding::Scalar(vec![-1.0, 0.0, 1.0])
    }

    /// Number of actions it encodes.
    ///
    /// ```
    /// assert_eq!(resq::ActionEncoding::OneHot(4).num_actions(), 4);
    /// ```
    pub fn num_actions(&self) -> usize {
        match self {
            ActionEncoding::Scalar(values) => values.len(),
            ActionEncoding::OneHot(n) => *n,
        }
    }

    /// Number of reservoir inputs it occupies.
    ///
    /// ```
    /// assert_eq!(resq::ActionEncoding::OneHot(4).width(), 4);
    /// ```
    pub fn width(&self) -> usize {
        match self {
            ActionEncoding::Scalar(_) => 1,
            ActionEncoding::OneHot(n) => *n,
        }
    }

    /// Writes the encoding of `action` into `out` (length [`width`](Self::width)).
    ///
    /// # Panics
    ///
    /// If `action` is out of range or `out` has the wrong length.
    ///
    /// ```
    /// let mut out = [0.0];
    /// resq::ActionEncoding::paper().write(0, &mut out);
    /// assert_eq!(out, [-1.0]);
    /// ```
    pub fn write(&self, action: usize, out: &mut [f64]) {
        assert_eq!(out.len(), self.width(), "encoding width");
        match self {
            ActionEncoding::Scalar(values) => out[0] = values[action],
            ActionEncoding::OneHot(n) => {
                assert!(action < *n, "action {action} out of {n}");
                out.fill(0.0);
                out[action] = 1.0;
            }
        }
    }

    /// Checks that there is at least one action and every value is finite.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming `actions`.
    ///
    /// ```
    /// assert!(resq::ActionEncoding::Scalar(vec![f64::NAN]).validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        let bad = match self {
            ActionEncoding::Scalar(values) if values.is_empty() => Some("[]".to_string()),
            ActionEncoding::Scalar(values) if values.len() > ActionMask::MAX_ACTIONS => {
                Some(format!("{} values", values.len()))
            }
            ActionEncoding::Scalar(values) => values
                .iter()
                .find(|v| !v.is_finite())
                .map(|v| v.to_string()),
            ActionEncoding::OneHot(0) => Some("OneHot(0)".into()),
            ActionEncoding::OneHot(n) if *n > ActionMask::MAX_ACTIONS => {
                Some(format!("OneHot({n})"))
            }
            ActionEncoding::OneHot(_) => None,
        };
        match bad {
            Some(value) => Err(Error::InvalidParameter {
                name: "actions",
                value,
                expected: "1 to 64 actions with finite values",
            }),
            None => Ok(()),
        }
    }
}

/// Configuration of a [`FittedQ`](crate::FittedQ) agent. Public fields, [`Default`] = the paper (§3.2),
/// checked by [`validate`](Self::validate) (and by [`FittedQ::new`](crate::FittedQ::new)).
///
/// | field | default (paper) | range | meaning |
/// |---|---|---|---|
/// | `reservoir` | [`ReservoirConfig::paper`] (n = 400, 10 inputs) | valid config | the critic's reservoir; `inputs` must be observation dim + action width |
/// | `ridge` | λ = 1e-4, intercept, Cholesky with pseudo-inverse fallback | valid [`Ridge`] | how the readout is fitted (see below) |
/// | `actions` | [`ActionEncoding::paper`] (−1, 0, +1) | ≥ 1 action, at most `reservoir.inputs` wide | how actions enter the reservoir |
/// | `epsilon` | [`EpsilonSchedule::paper`] | values in [0, 1] | exploration probability per decision |
/// | `horizon` | 40 | ≥ 0 | h of the h-step return, eq. (4) (h + 1 rewards) |
/// | `discount` | 1.0 | [0, 1] | γ of eq. (4) |
/// | `retrain_every` | 1 500 | ≥ 1 | decisions between refits |
/// | `window` | 50 000 | ≥ 1 | refits use the samples of the last `window` decisions |
/// | `eviction` | [`WindowEviction::Sample`] | — | samples leave the window exactly on time (`Sample`: kept per-bin sums make a scheduled refit cost one rank-k product; `SampleLowMemory`: two), or in their refit batches (`Batch`) |
/// | `learn_from_exploration` | `false` | bool | whether exploratory decisions are samples too (paper: no) |
/// | `absorbing` | [`AbsorbingReward::default`] | — | how rewards extend past an episode's end |
/// | `rebuild_every` | 100 | ≥ 0 | when expired samples are removed by rank-k products (`SampleLowMemory`, or `Sample` without bins), refits between exact rebuilds of the accumulator from the window (0 = never); kept sums need none |
/// | `seed` | 0 | any | seeds the reservoir, the exploration and the environment streams |
/// | `refit_threads` | 1 | ≥ 1 | threads of each refit's matrix products ([`NormalEquations::with_threads`](crate::NormalEquations::with_threads)); results are reproducible for a given value |
/// | `critic` | [`Critic::Batch`] | valid learner config | batch ridge on the window (the paper), or an online RLS / LMS readout that replaces the window by forgetting |
///
/// The paper fits by plain least squares (λ = 0). Early refits have fewer samples than
/// the 401 unknowns, so the default adds a negligible ridge (1e-4 against Gram diagonals
/// of order 10³) and falls back to the pseudo-inverse if the system is still not
/// positive definite.
///
/// ```
/// let config = resq::FittedQConfig::default();
/// assert_eq!(config.horizon, 40);
/// assert!(config.validate().is_ok());
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FittedQConfig {
    /// The critic's reservoir. Its `inputs` is derived by [`FittedQ::new`](crate::FittedQ::new)
    /// (observation dimension + action width); the value given here is replaced.
    // (Checked by `FittedQConfig::validate`.)
    #[cfg_attr(feature = "serde", serde(with = "ReservoirConfig"))]
    pub reservoir: ReservoirConfig,
    /// The readout's regression.
    pub ridge: Ridge,
    /// The action encoding.
    pub actions: ActionEncoding,
    /// The ε schedule.
    pub epsilon: EpsilonSchedule,
    /// Horizon h of the h-step return.
    pub horizon: usize,
    /// Discount γ.
    pub discount: f64,
    /// Decisions between refits.
    pub retrain_every: u64,
    /// Window length in decisions.
    pub window: u64,
    /// How samples leave the window.
    pub eviction: WindowEviction,
    /// Whether exploratory decisions become samples.
    pub learn_from_exploration: bool,
    /// Reward extension past an episode's end.
    pub absorbing: AbsorbingReward,
    /// Refits between exact rebuilds of the accumulator, when samples are removed by
    /// products (0 = never).
    pub rebuild_every: u64,
    /// Master seed.
    pub seed: u64,
    /// Threads of each refit's matrix products (1: sequential, best when several runs
    /// share the cores).
    #[cfg_attr(feature = "serde", serde(default = "one_thread"))]
    pub refit_threads: usize,
    /// The readout learner (configs saved without it load as [`Critic::Batch`]).
    #[cfg_attr(feature = "serde", serde(default))]
    pub critic: Critic,
    /// Keeps this struct open to new fields: build it with `..` from a preset
    /// (`..Default::default()`), never field by field.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub non_exhaustive: crate::NonExhaustive,
}

#[cfg(feature = "serde")]
fn one_thread() -> usize {
    1
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(FittedQConfig, "fitted-q config");

impl Default for FittedQConfig {
    fn default() -> Self {
        Self::paper()
    }
}

impl FittedQConfig {
    /// The paper's settings (§3.2); see the table on [`FittedQConfig`].
    ///
    /// ```
    /// assert_eq!(resq::FittedQConfig::paper().window, 50_000);
    /// ```
    pub fn paper() -> Self {
        FittedQConfig {
            reservoir: ReservoirConfig::paper(),
            ridge: Ridge {
                lambda: 1e-4,
                fit_intercept: true,
                solver: Solver::CholeskyOrPseudoInverse { rcond: 1e-12 },
                ..Ridge::default()
            },
            actions: ActionEncoding::paper(),
            epsilon: EpsilonSchedule::paper(),
            horizon: 40,
            discount: 1.0,
            retrain_every: 1_500,
            window: 50_000,
            eviction: WindowEviction::Sample,
            learn_from_exploration: false,
            absorbing: AbsorbingReward::default(),
            rebuild_every: 100,
            seed: 0,
            refit_threads: 1,
            critic: Critic::Batch,
            non_exhaustive: crate::NonExhaustive::default(),
        }
    }

    /// Checks every field (the reservoir and ridge configs included).
    ///
    /// # Errors
    ///
    /// [`Error::InvalidParameter`] naming the first bad field.
    ///
    /// ```
    /// let bad = resq::FittedQConfig { discount: 1.5, ..Default::default() };
    /// assert!(matches!(bad.validate(), Err(resq::Error::InvalidParameter { name: "discount", .. })));
    /// // Four one-hot action inputs do not fit a reservoir with three inputs.
    /// let mut wide = resq::FittedQConfig { actions: resq::ActionEncoding::OneHot(4), ..Default::default() };
    /// wide.reservoir.inputs = 3;
    /// assert!(matches!(wide.validate(), Err(resq::Error::InvalidParameter { name: "actions", .. })));
    /// ```
    pub fn validate(&self) -> Result<()> {
        self.reservoir.validate()?;
        self.ridge.validate()?;
        self.actions.validate()?;
        if self.actions.width() > self.reservoir.inputs {
            // The encoded action is part of the reservoir's input.
            return Err(Error::InvalidParameter {
                name: "actions",
                value: format!("an encoding {} wide", self.actions.width()),
                expected: "at most reservoir.inputs wide (the action is part of the input)",
            });
        }
        self.critic.validate()?;
        if !(0.0..=1.0).contains(&self.discount) {
            return Err(Error::InvalidParameter {
                name: "discount",
                value: self.discount.to_string(),
                expected: "in [0, 1]",
            });
        }
        if self.retrain_every == 0 {
            return Err(Error::InvalidParameter {
                name: "retrain_every",
                value: "0".into(),
                expected: "at least 1 decision",
            });
        }
        if self.refit_threads == 0 {
            return Err(Error::InvalidParameter {
                name: "refit_threads",
                value: "0".into(),
                expected: "at least 1 thread",
            });
        }
        if self.window == 0 {
            return Err(Error::InvalidParameter {
                name: "window",
                value: "0".into(),
                expected: "at least 1 decision",
            });
        }
        // Saturating: a window of u64::MAX decisions must not wrap to a small count.
        let batches = self.window.div_ceil(self.retrain_every).saturating_add(1);
        if self.eviction == WindowEviction::Batch && batches > MAX_WINDOW_BATCHES {
            return Err(Error::InvalidParameter {
                name: "eviction",
                value: format!("Batch with {batches} batches (window / retrain_every)"),
                expected: "at most 256 batches (each keeps 8(n+1)² bytes): use WindowEviction::Sample",
            });
        }
        for (name, ext) in [
            ("absorbing.success", self.absorbing.success),
            ("absorbing.failure", self.absorbing.failure),
            ("absorbing.truncation", self.absorbing.truncation),
        ] {
            if let RewardExtension::Constant(r) = ext
                && !r.is_finite()
            {
                return Err(Error::InvalidParameter {
                    name,
                    value: r.to_string(),
                    expected: "a finite reward",
                });
            }
        }
        Ok(())
    }
}

/// The most refit batches [`WindowEviction::Batch`] may keep (memory 8(n+1)² bytes each):
/// `window / retrain_every + 1` must not exceed it. [`WindowEviction::Sample`] keeps
/// eviction bins only up to this many too (beyond it, it removes samples by products).
///
/// ```
/// use resq::{FittedQConfig, WindowEviction};
/// let too_many = FittedQConfig {
///     retrain_every: 10, // 5 001 batches
///     eviction: WindowEviction::Batch,
///     ..FittedQConfig::paper()
/// };
/// assert!(too_many.validate().is_err());
/// let exact = FittedQConfig { eviction: WindowEviction::Sample, ..too_many };
/// assert!(exact.validate().is_ok());
/// assert_eq!(resq::fitted_q::MAX_WINDOW_BATCHES, 256);
/// ```
pub const MAX_WINDOW_BATCHES: u64 = 256;

#[cfg(test)]
mod tests {
    use super::*;

    fn tripped(config: FittedQConfig) -> &'static str {
        match config.validate() {
            Err(Error::InvalidParameter { name, .. }) => name,
            other => panic!("expected an invalid parameter, got {other:?}"),
        }
    }

    #[test]
    fn every_validation_rule_trips_on_its_field() {
        let paper = FittedQConfig::paper;
        assert!(paper().validate().is_ok());
        for discount in [-0.1, 1.5, f64::NAN] {
            assert_eq!(
                tripped(FittedQConfig {
                    discount,
                    ..paper()
                }),
                "discount"
            );
        }
        let zero_retrain = FittedQConfig {
            retrain_every: 0,
            ..paper()
        };
        assert_eq!(tripped(zero_retrain), "retrain_every");
        assert_eq!(
            tripped(FittedQConfig {
                window: 0,
                ..paper()
            }),
            "window"
        );
        let no_threads = FittedQConfig {
            refit_threads: 0,
            ..paper()
        };
        assert_eq!(tripped(no_threads), "refit_threads");
        let too_many_batches = FittedQConfig {
            retrain_every: 100,
            eviction: WindowEviction::Batch,
            ..paper()
        };
        assert_eq!(tripped(too_many_batches), "eviction");
        let endless_window = FittedQConfig {
            window: u64::MAX,
            retrain_every: 1,
            eviction: WindowEviction::Batch,
            ..paper()
        };
        assert_eq!(tripped(endless_window), "eviction");
        let absorbing = AbsorbingReward {
            failure: RewardExtension::Constant(f64::INFINITY),
            ..AbsorbingReward::default()
        };
        let bad_reward = FittedQConfig {
            absorbing,
            ..paper()
        };
        assert_eq!(tripped(bad_reward), "absorbing.failure");
        let bad_reservoir = FittedQConfig {
            reservoir: ReservoirConfig {
                leak_rate: 0.0,
                ..ReservoirConfig::paper()
            },
            ..paper()
        };
        assert_eq!(tripped(bad_reservoir), "leak_rate");
    }
}
