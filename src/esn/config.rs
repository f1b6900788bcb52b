//! Hyperparameters of an [`Esn`] and their validation.

use super::{Esn, EsnLearner};
use crate::{Error, Readout, ReservoirConfig, Result, Ridge};
use rand::Rng;

/// Hyperparameters of an [`Esn`]: the reservoir, the readout's features and training,
/// output feedback and state noise. [`build`](Self::build) validates them and draws the
/// weights.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `reservoir` | paper's, `inputs: 1`, `leak_rate: 1.0` | valid [`ReservoirConfig`] | W, W_in, b; `reservoir.inputs` is the driving input dimension m (0 allowed with feedback) |
/// | `outputs` | 1 | ≥ 1 | output dimension o |
/// | `washout` | 100 | ≥ 0 | states dropped at the start of every training sequence |
/// | `ridge` | [`Ridge::default`] | valid [`Ridge`] | λ, the solver, and whether the constant feature (intercept) is fitted |
/// | `input_to_readout` | `true` | — | the input u(t) is a readout feature |
/// | `feedback_scaling` | `None` | finite, ≠ 0 | `Some(s)`: feed the previous output back through `W_fb` scaled by s |
/// | `state_noise` | 0 | finite, ≥ 0 | amplitude ν of uniform noise on the state during training |
/// | `noise_seed` | 0 | — | seed of the training noise |
/// | `learner` | [`EsnLearner::Ridge`] | valid [`EsnLearner`] | the readout learner: ridge with `ridge`, or online RLS / LMS (see [`Esn::fit`]) |
/// | `sum_parts` | 1 | ≥ 1 | parts the Gram rows that the second thread of a ridge fit sums are split into, run in parallel on rayon's global pool (see [`Esn::fit`](super::Esn::fit)); the fit depends on this number, never on the thread count |
///
/// **Feedback.** `W_fb` (units × o) is drawn exactly like `W_in`, from
/// `reservoir.input_weights` and `reservoir.input_density`: the reservoir is built with
/// m + o input columns, the last o are `W_fb / s`, and the fed-back value is multiplied by
/// s, so the network computes `x(t) = (1−α) x(t−1) + α f(W x(t−1) + W_in u(t) + W_fb y(t−1) + b)`.
///
/// **Noise.** During training only, after every update each unit gets an independent
/// draw of `U(−ν, ν)` (Jaeger's stabilization of generators). Sequence i uses its own
/// stream, seeded by `noise_seed` and i, so the harvest does not depend on the thread
/// count.
///
/// ```
/// use resq::{EsnConfig, ReservoirConfig};
/// let config = EsnConfig {
///     reservoir: ReservoirConfig { units: 50, inputs: 1, ..ReservoirConfig::paper() },
///     washout: 20,
///     feedback_scaling: Some(0.5),
///     ..EsnConfig::default()
/// };
/// config.validate()?;
/// assert_eq!(config.features(), 51); // 50 units + the input
/// assert!(EsnConfig { state_noise: -1.0, ..config }.validate().is_err());
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(remote = "Self"))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct EsnConfig {
    /// The reservoir; its `inputs` is the driving input dimension m (the feedback columns
    /// are added by [`build`](Self::build)).
    // (Checked by `EsnConfig::validate` with the feedback columns added: with m = 0 it is
    // not a valid config on its own.)
    #[cfg_attr(feature = "serde", serde(with = "ReservoirConfig"))]
    pub reservoir: ReservoirConfig,
    /// Output dimension o.
    pub outputs: usize,
    /// States dropped at the start of every training sequence.
    pub washout: usize,
    /// How the ridge learner fits the readout; `fit_intercept` is the constant feature.
    pub ridge: Ridge,
    /// Whether the input u(t) is a readout feature (after the state).
    pub input_to_readout: bool,
    /// Scaling of the output feedback, `None` for no feedback.
    pub feedback_scaling: Option<f64>,
    /// Amplitude ν ≥ 0 of the uniform training noise on the state.
    pub state_noise: f64,
    /// Seed of the training noise.
    pub noise_seed: u64,
    /// Parts the second thread's share of each block's ridge sums is split into (run in
    /// parallel), ≥ 1.
    pub sum_parts: usize,
    /// The readout learner (models saved without it load as ridge).
    ///
    /// ```
    /// use resq::esn::EsnLearner;
    /// use resq::readout::LmsConfig;
    /// let config = resq::EsnConfig { learner: EsnLearner::Lms(LmsConfig::default()), ..Default::default() };
    /// config.validate()?;
    /// assert_eq!(resq::EsnConfig::default().learner, EsnLearner::Ridge);
    /// # Ok::<(), resq::Error>(())
    /// ```
    #[cfg_attr(feature = "serde", serde(default))]
    pub learner: EsnLearner,
    /// Keeps this struct open to new fields: build it with `..` from a preset
    /// (`..EsnConfig::default()`), never field by field.
    #[cfg_attr(feature = "serde", serde(skip))]
    pub non_exhaustive: crate::NonExhaustive,
}

#[cfg(feature = "serde")]
crate::io::validated_on_load!(EsnConfig, "esn config");

impl Default for EsnConfig {
    /// One input, one output, the paper's reservoir without leak (α = 1), washout 100,
    /// input-to-readout connections, the ridge learner with the default ridge, no feedback,
    /// no noise.
    ///
    /// ```
    /// let c = resq::EsnConfig::default();
    /// assert_eq!((c.reservoir.inputs, c.outputs, c.washout), (1, 1, 100));
    /// ```
    fn default() -> Self {
        EsnConfig {
            reservoir: ReservoirConfig {
                inputs: 1,
                leak_rate: 1.0,
                ..ReservoirConfig::paper()
            },
            outputs: 1,
            washout: 100,
            ridge: Ridge::default(),
            input_to_readout: true,
            feedback_scaling: None,
            state_noise: 0.0,
            noise_seed: 0,
            sum_parts: 1,
            learner: EsnLearner::Ridge,
            non_exhaustive: crate::NonExhaustive::default(),
        }
    }
}

impl EsnConfig {
    /// Driving input dimension m.
    ///
    /// ```
    /// assert_eq!(resq::EsnConfig::default().inputs(), 1);
    /// ```
    pub fn inputs(&self) -> usize {
        self.reservoir.inputs
    }

    /// Output columns fed back (o with feedback, else 0).
    ///
    /// ```
    /// let c = resq::EsnConfig { feedback_scaling: Some(1.0), ..Default::default() };
    /// assert_eq!(c.feedback_inputs(), 1);
    /// ```
    pub fn feedback_inputs(&self) -> usize {
        if self.feedback_scaling.is_some() {
            self.outputs
        } else {
            0
        }
    }

    /// Length of the readout's feature vector `z(t) = [x(t); u(t)]`: units, plus m if
    /// `input_to_readout` (the constant is the readout's intercept, not counted).
    ///
    /// ```
    /// let c = resq::EsnConfig { input_to_readout: false, ..Default::default() };
    /// assert_eq!(c.features(), 400);
    /// ```
    pub fn features(&self) -> usize {
        self.reservoir.units
            + if self.input_to_readout {
                self.inputs()
            } else {
                0
            }
    }

    /// The configuration the reservoir is built with: `reservoir` with m + feedback input
    /// columns.
    ///
    /// ```
    /// let c = resq::EsnConfig { feedback_scaling: Some(1.0), ..Default::default() };
    /// assert_eq!(c.reservoir_config().inputs, 2);
    /// ```
    pub fn reservoir_config(&self) -> ReservoirConfig {
        ReservoirConfig {
            inputs: self.inputs() + self.feedback_inputs(),
            ..self.reservoir.clone()
        }
    }

    /// Checks every field against the table on [`EsnConfig`].
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad field (`outputs`, `inputs`,
    /// `feedback_scaling`, `sum_parts`, `state_noise`), or the errors of
    /// [`ReservoirConfig::validate`], [`Ridge::validate`] and [`EsnLearner::validate`].
    ///
    /// ```
    /// use resq::{EsnConfig, Error};
    /// let bad = EsnConfig { outputs: 0, ..EsnConfig::default() };
    /// assert!(matches!(bad.validate(), Err(Error::InvalidParameter { name: "outputs", .. })));
    /// ```
    pub fn validate(&self) -> Result<()> {
        let invalid = |name, value: String, expected| {
            Err(Error::InvalidParameter {
                name,
                value,
                expected,
            })
        };
        if self.outputs == 0 {
            return invalid("outputs", "0".into(), ">= 1");
        }
        if let Some(s) = self.feedback_scaling
            && !(s.is_finite() && s != 0.0)
        {
            return invalid("feedback_scaling", s.to_string(), "finite and non-zero");
        }
        // The derived sizes (reservoir inputs with feedback, readout features) must not
        // wrap: a loaded file can hold any count.
        let driven = self.inputs().checked_add(self.feedback_inputs());
        let features = self.reservoir.units.checked_add(self.inputs());
        if driven.is_none() || features.is_none() {
            return invalid(
                "inputs",
                format!(
                    "{} inputs + {} fed-back outputs, {} units",
                    self.inputs(),
                    self.feedback_inputs(),
                    self.reservoir.units
                ),
                "counts whose sums fit in usize",
            );
        }
        if self.inputs() + self.feedback_inputs() == 0 {
            return invalid("inputs", "0".into(), ">= 1 unless there is feedback");
        }
        if self.sum_parts == 0 {
            return invalid("sum_parts", "0".into(), ">= 1");
        }
        if !(self.state_noise.is_finite() && self.state_noise >= 0.0) {
            return invalid(
                "state_noise",
                self.state_noise.to_string(),
                "finite and >= 0",
            );
        }
        self.reservoir_config().validate()?;
        self.ridge.validate()?;
        self.learner.validate()
    }

    /// Validates and draws the reservoir (W, W_in, W_fb, b) from `rng`; the readout starts
    /// at zero until [`Esn::fit`]. Same seed, same network. Cost: that of
    /// [`ReservoirConfig::build`].
    ///
    /// # Errors
    /// As [`validate`](Self::validate) and [`ReservoirConfig::build`];
    /// [`Error::TooLarge`] if the readout (features × outputs weights) cannot be allocated.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.reservoir().units(), 400);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn build<R: Rng + ?Sized>(&self, rng: &mut R) -> Result<Esn> {
        self.validate()?;
        // The readout first: a size it cannot have fails before the reservoir is drawn.
        let readout = Readout::try_zeros(self.features(), self.outputs)?;
        let reservoir = self.reservoir_config().build(rng)?;
        Ok(Esn::assemble(self.clone(), reservoir, readout))
    }
}
