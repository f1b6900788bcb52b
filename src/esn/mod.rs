//! Echo state networks for time series: drive a [`Reservoir`] with a series, drop a
//! washout, fit a linear readout, then predict open loop or run closed loop as a
//! generator.
//!
//! The model, [`Esn`], computes for inputs u(t) ∈ ℝᵐ and outputs y(t) ∈ ℝᵒ
//!
//! `x(t) = (1−α) x(t−1) + α f(W x(t−1) + W_in u(t) + W_fb y(t−1) + b)`, `x(−1) = 0`,
//! `ŷ(t) = W_out z(t) + b_out`, `z(t) = [x(t); u(t)]`,
//!
//! where the readout features are, in this order, the n reservoir units and (if
//! [`EsnConfig::input_to_readout`]) the m inputs; the constant feature is the intercept
//! `b_out`, fitted unpenalized when `ridge.fit_intercept` is set (or by the online
//! learner chosen in [`EsnConfig::learner`]). The `W_fb` term exists
//! only with [`EsnConfig::feedback_scaling`]. Training ([`Esn::fit`]) uses teacher
//! forcing: y(t−1) is the target. Predicting ([`Esn::predict`]) feeds back the model's
//! own output; generating ([`Esn::generate`]) also feeds that output in as the next
//! input.
//!
//! ```
//! use resq::{EsnConfig, ReservoirConfig, Sequence, WeightDistribution, datasets, metrics};
//!
//! let params = datasets::MackeyGlass { transient: 500, ..Default::default() };
//! let series: Vec<f64> = datasets::mackey_glass(&params, 1_300, &mut resq::seeded_rng(0))?
//!     .iter().map(|v| v - 0.9).collect();
//! let (inputs, targets) = datasets::forecast_pairs(&series, 1, 1)?; // u(t) = s(t), y(t) = s(t+1)
//! let config = EsnConfig {
//!     reservoir: ReservoirConfig {
//!         units: 100,
//!         inputs: 1,
//!         leak_rate: 0.5,
//!         spectral_radius: 1.0,
//!         input_weights: WeightDistribution::Uniform { low: -1.0, high: 1.0 },
//!         ..EsnConfig::default().reservoir
//!     },
//!     ..EsnConfig::default()
//! };
//! let mut esn = config.build(&mut resq::seeded_rng(1))?;
//! esn.fit(&[Sequence::new(&inputs[..1_000], &targets[..1_000])])?;
//! let mut state = esn.warm_up(&inputs[..1_000], Some(&targets[..1_000]))?;
//! let forecast = esn.generate(&mut state, 30)?; // s(1001), …, s(1030)
//! assert!(metrics::nrmse(&forecast, &targets[1_000..1_030])? < 0.1);
//! # Ok::<(), resq::Error>(())
//! ```

mod config;
mod generate;
mod harvest;
mod learner;
#[cfg(feature = "serde")]
mod serde_impl;
#[cfg(test)]
mod tests;

pub use config::EsnConfig;
pub use learner::EsnLearner;

use crate::error::{check_finite, check_len};
use crate::{Error, Readout, Reservoir, Result, State};

/// An echo state network: a [`Reservoir`] and a trained linear [`Readout`] over the
/// features `[x(t); u(t)]` (see the [module docs](self) for the equations).
///
/// Built untrained by [`EsnConfig::build`] (the readout is zero), trained by
/// [`fit`](Self::fit) (or by any [`Trainer`](crate::readout::Trainer) on
/// [`harvest`](Self::harvest)ed features, then [`set_readout`](Self::set_readout)), run by
/// [`warm_up`](Self::warm_up) / [`warm_up_from`](Self::warm_up_from),
/// [`predict`](Self::predict) and [`generate`](Self::generate). Serializable (feature
/// `serde`); loading checks every shape and value, and the checksums of the reservoir,
/// the readout and the feedback scaling (see [`io`](crate::io)).
///
/// ```
/// use resq::{EsnConfig, ReservoirConfig, Sequence};
/// // Learn y(t) = u(t−1): a one-step memory.
/// let u: Vec<f64> = (0..600).map(|t| ((t * 37) % 11) as f64 / 10.0 - 0.5).collect();
/// let y: Vec<f64> = std::iter::once(0.0).chain(u[..599].iter().copied()).collect();
/// let config = EsnConfig {
///     reservoir: ReservoirConfig { units: 50, inputs: 1, ..EsnConfig::default().reservoir },
///     washout: 10,
///     ..EsnConfig::default()
/// };
/// let mut esn = config.build(&mut resq::seeded_rng(3))?;
/// esn.fit(&[Sequence::new(&u, &y)])?;
/// let mut state = esn.zero_state();
/// let predicted = esn.predict(&mut state, &u)?;
/// assert!(resq::metrics::nrmse(&predicted[10..], &y[10..])? < 0.05);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(try_from = "serde_impl::EsnData")
)]
pub struct Esn {
    config: EsnConfig,
    reservoir: Reservoir,
    readout: Readout,
}

/// One training sequence: inputs (row-major T × m) and targets (row-major T × o). An
/// [`Esn`] without driving inputs (m = 0) takes an empty `inputs`.
///
/// ```
/// let s = resq::Sequence::new(&[1.0, 2.0], &[2.0, 3.0]);
/// assert_eq!(s.targets, &[2.0, 3.0]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sequence<'a> {
    /// u(0), …, u(T−1), row-major.
    pub inputs: &'a [f64],
    /// y(0), …, y(T−1), row-major.
    pub targets: &'a [f64],
}

impl<'a> Sequence<'a> {
    /// A sequence from its inputs and targets (checked when used).
    ///
    /// ```
    /// let s = resq::Sequence::new(&[], &[1.0]);
    /// assert!(s.inputs.is_empty());
    /// ```
    pub fn new(inputs: &'a [f64], targets: &'a [f64]) -> Self {
        Sequence { inputs, targets }
    }
}

/// The running state of an [`Esn`]: the reservoir state x(t) and the value fed back and
/// (when generating) fed in at the next step — the last target after a teacher-forced
/// warm-up, else the last output.
///
/// ```
/// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
/// let state = esn.zero_state();
/// assert_eq!(state.last_output(), &[0.0]);
/// assert_eq!(state.reservoir().len(), 400);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct EsnState {
    reservoir: State,
    last_output: Vec<f64>,
    /// The reservoir's input `[u(t); s · y(t−1)]`.
    drive: Vec<f64>,
}

impl EsnState {
    /// The reservoir state x(t).
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert!(esn.zero_state().reservoir().as_slice().iter().all(|&x| x == 0.0));
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn reservoir(&self) -> &State {
        &self.reservoir
    }

    /// The output value carried to the next step.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.zero_state().last_output().len(), 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn last_output(&self) -> &[f64] {
        &self.last_output
    }
}

impl Esn {
    pub(crate) fn assemble(config: EsnConfig, reservoir: Reservoir, readout: Readout) -> Self {
        Esn {
            config,
            reservoir,
            readout,
        }
    }

    /// The configuration it was built with.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.config().washout, 100);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn config(&self) -> &EsnConfig {
        &self.config
    }

    /// The reservoir (its inputs are u then the feedback columns).
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.reservoir().inputs(), 1);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn reservoir(&self) -> &Reservoir {
        &self.reservoir
    }

    /// The readout (zero until [`fit`](Self::fit)); its
    /// [`diagnostics`](Readout::diagnostics) tell how the last fit went.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.readout().n_features(), 401);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// Replaces the readout, e.g. with one trained on [`harvest`](Self::harvest)ed
    /// features by a [`Trainer`](crate::readout::Trainer) or by hand.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if it does not map
    /// [`features`](EsnConfig::features) to [`outputs`](EsnConfig::outputs) values;
    /// [`Error::InvalidParameter`] (`readout`) for a non-zero intercept when the
    /// configured learner fits none (the model's file could not be loaded). The readout
    /// is unchanged on error.
    ///
    /// ```
    /// let mut esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// let mut weights = vec![0.0; 401];
    /// weights[400] = 1.0; // the input feature: ŷ(t) = u(t)
    /// esn.set_readout(resq::Readout::new(weights, vec![0.0])?)?;
    /// assert_eq!(esn.predict(&mut esn.zero_state(), &[0.25])?, vec![0.25]);
    /// assert!(esn.set_readout(resq::Readout::zeros(3, 1)).is_err());
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn set_readout(&mut self, readout: Readout) -> Result<()> {
        match readout_mismatch(&self.config, &readout) {
            Some(ReadoutMismatch::Shape) => {
                check_len(
                    "readout features",
                    self.config.features(),
                    readout.n_features(),
                )?;
                check_len("readout outputs", self.config.outputs, readout.n_outputs())
            }
            Some(ReadoutMismatch::Intercept) => Err(Error::InvalidParameter {
                name: "readout",
                value: format!("intercept {:?}", readout.intercept()),
                expected: "zeros (the configured learner fits no intercept)",
            }),
            None => {
                self.readout = readout;
                Ok(())
            }
        }
    }

    /// x = 0 and a zero fed-back value: the state every training sequence starts from.
    ///
    /// ```
    /// let esn = resq::EsnConfig::default().build(&mut resq::seeded_rng(0))?;
    /// assert_eq!(esn.zero_state().reservoir().len(), 400);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn zero_state(&self) -> EsnState {
        EsnState {
            reservoir: self.reservoir.zero_state(),
            last_output: vec![0.0; self.config.outputs],
            drive: vec![0.0; self.reservoir.inputs()],
        }
    }

    /// Checks that `state` belongs to this network.
    fn check_state(&self, state: &EsnState) -> Result<()> {
        check_len("state", self.reservoir.units(), state.reservoir.len())?;
        check_len("last output", self.config.outputs, state.last_output.len())?;
        check_len("state drive", self.reservoir.inputs(), state.drive.len())?;
        check_finite("state", state.reservoir.as_slice())?;
        check_finite("last output", &state.last_output)
    }

    /// Number of steps in `inputs` (row-major × m), or in `targets` when m = 0; checks
    /// both shapes and finiteness.
    fn check_sequence(&self, inputs: &[f64], targets: Option<&[f64]>) -> Result<usize> {
        let (m, o) = (self.config.inputs(), self.config.outputs);
        let steps = match (m, targets) {
            (0, Some(y)) => y.len() / o,
            (0, None) => 0,
            _ => inputs.len() / m,
        };
        check_len("inputs", steps * m, inputs.len())?;
        check_finite("inputs", inputs)?;
        if let Some(y) = targets {
            check_len("targets", steps * o, y.len())?;
            check_finite("targets", y)?;
        }
        Ok(steps)
    }

    /// One update with input `u` and fed-back value `fed_back` (unchecked).
    fn advance(&self, state: &mut EsnState, u: &[f64], fed_back: &[f64]) {
        let m = u.len();
        state.drive[..m].copy_from_slice(u);
        if let Some(s) = self.config.feedback_scaling {
            for (d, y) in state.drive[m..].iter_mut().zip(fed_back) {
                *d = s * y;
            }
        }
        self.reservoir
            .step_unchecked(&mut state.reservoir, &state.drive);
    }

    /// `ŷ = W_out [x; u] + b_out` into `out`, without building the feature vector.
    fn output_into(&self, x: &[f64], u: &[f64], out: &mut [f64]) {
        let (n, f) = (x.len(), self.readout.n_features());
        let weights = self.readout.weights();
        for (o, y) in out.iter_mut().enumerate() {
            let w = &weights[o * f..(o + 1) * f];
            let mut value = crate::simd::dot(&w[..n], x) + self.readout.intercept()[o];
            if self.config.input_to_readout {
                value += crate::simd::dot(&w[n..], u);
            }
            *y = value;
        }
    }
}

/// How a readout does not fit a network's config.
enum ReadoutMismatch {
    /// Not features × outputs.
    Shape,
    /// A non-zero intercept where the learner fits none.
    Intercept,
}

fn readout_mismatch(config: &EsnConfig, readout: &Readout) -> Option<ReadoutMismatch> {
    if readout.n_features() != config.features() || readout.n_outputs() != config.outputs {
        Some(ReadoutMismatch::Shape)
    } else if !config.learner.fits_intercept(&config.ridge)
        && readout.intercept().iter().any(|&b| b != 0.0)
    {
        Some(ReadoutMismatch::Intercept)
    } else {
        None
    }
}

/// The error for an output that became NaN or infinite at `step`.
fn diverged(step: usize) -> Error {
    Error::NotFinite {
        what: "generated output (step)",
        index: step,
    }
}
