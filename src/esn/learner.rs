//! [`EsnLearner`]: which readout learner [`Esn::fit`](super::Esn::fit) uses.

use crate::readout::{GramPart, Lms, LmsConfig, Rls, RlsConfig, RowStream, Trainer};
use crate::{Readout, Result, Ridge};

/// How an [`Esn`](super::Esn)'s readout is learned from the harvested features.
///
/// An enum in [`EsnConfig`](super::EsnConfig) rather than a type parameter of `Esn`, so
/// configs and saved models keep one type whatever the learner (a model saved before
/// this field existed loads as [`Ridge`](Self::Ridge)) and the choice can be made at run
/// time. The learners are the [`Trainer`]s of [`readout`](crate::readout).
///
/// | variant | how the features are used | intercept | cost of a fit (T kept steps, F features) |
/// |---|---|---|---|
/// | `Ridge` (default) | summed into normal equations, solved once with the config's `ridge` | `ridge.fit_intercept` | O(T · F²) + O(F³) |
/// | `Rls(config)` | one RLS update per step, in sequence order, then time order | `config.fit_intercept` | O(T · F²), no solve |
/// | `Lms(config)` | one LMS step per step, in the same order | `config.fit_intercept` | O(T · F) |
///
/// Every [`fit`](super::Esn::fit) starts the online learner afresh. The online learners
/// see the rows one by one in a fixed order (sequence 0's kept steps in time order, then
/// sequence 1's, …), and each sequence is harvested on its own, so the fit does not
/// depend on the thread count. With an online learner the config's `ridge` and
/// `sum_parts` have no effect.
///
/// ```
/// use resq::esn::EsnLearner;
/// use resq::readout::RlsConfig;
/// use resq::{EsnConfig, ReservoirConfig, Sequence};
/// let config = EsnConfig {
///     reservoir: ReservoirConfig { units: 30, inputs: 1, ..EsnConfig::default().reservoir },
///     washout: 10,
///     learner: EsnLearner::Rls(RlsConfig { delta: 1e2, ..Default::default() }),
///     ..EsnConfig::default()
/// };
/// let u: Vec<f64> = (0..300).map(|t| ((t * 37) % 11) as f64 / 10.0 - 0.5).collect();
/// let mut esn = config.build(&mut resq::seeded_rng(0))?;
/// esn.fit(&[Sequence::new(&u, &u)])?; // learn y(t) = u(t)
/// let predicted = esn.predict(&mut esn.zero_state(), &u)?;
/// assert!(resq::metrics::nrmse(&predicted[10..], &u[10..])? < 0.01);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum EsnLearner {
    /// Batch ridge regression with the config's `ridge`.
    #[default]
    Ridge,
    /// Recursive least squares ([`Rls`]).
    Rls(RlsConfig),
    /// Least mean squares ([`Lms`]).
    Lms(LmsConfig),
}

impl EsnLearner {
    /// Checks the learner's configuration (nothing to check for `Ridge`, whose `ridge`
    /// the [`EsnConfig`](super::EsnConfig) validates).
    ///
    /// # Errors
    /// As [`RlsConfig::validate`] / [`LmsConfig::validate`].
    ///
    /// ```
    /// use resq::esn::EsnLearner;
    /// let bad = EsnLearner::Lms(resq::readout::LmsConfig { learning_rate: 3.0, ..Default::default() });
    /// assert!(bad.validate().is_err());
    /// assert!(EsnLearner::Ridge.validate().is_ok());
    /// ```
    pub fn validate(&self) -> Result<()> {
        match self {
            EsnLearner::Ridge => Ok(()),
            EsnLearner::Rls(config) => config.validate(),
            EsnLearner::Lms(config) => config.validate(),
        }
    }

    /// Whether the readout it trains has an intercept, given the config's `ridge`.
    ///
    /// ```
    /// use resq::esn::EsnLearner;
    /// use resq::readout::RlsConfig;
    /// let rls = EsnLearner::Rls(RlsConfig { fit_intercept: false, ..Default::default() });
    /// assert!(!rls.fits_intercept(&resq::Ridge::default()));
    /// assert!(EsnLearner::Ridge.fits_intercept(&resq::Ridge::default()));
    /// ```
    pub fn fits_intercept(&self, ridge: &Ridge) -> bool {
        match self {
            EsnLearner::Ridge => ridge.fit_intercept,
            EsnLearner::Rls(config) => config.fit_intercept,
            EsnLearner::Lms(config) => config.fit_intercept,
        }
    }
}

/// What a fit accumulates the harvested rows into.
pub(super) enum Accumulator {
    /// Normal-equation sums, solved with the ridge at the end.
    Sums(RowStream, Ridge),
    /// An online learner, fed row by row.
    Online(Box<dyn Trainer + Send>),
}

/// The side of a fit that absorbs each harvested block after the harvesting thread is
/// done with it (on its own thread).
pub(super) enum Consumer<'a> {
    /// The Gram rows and cross products the harvesting thread does not sum.
    Sums(GramPart<'a>),
    /// The online learner.
    Online(&'a mut (dyn Trainer + Send)),
}

impl Accumulator {
    /// An empty accumulator for `learner` over `features` × `outputs`; the Gram rows the
    /// harvesting thread does not sum are split into `sum_parts` parts.
    pub(super) fn new(
        learner: &EsnLearner,
        ridge: &Ridge,
        features: usize,
        outputs: usize,
        sum_parts: usize,
    ) -> Result<Self> {
        Ok(match learner {
            EsnLearner::Ridge => {
                Accumulator::Sums(RowStream::new(features, outputs, sum_parts)?, *ridge)
            }
            EsnLearner::Rls(config) => {
                Accumulator::Online(Box::new(Rls::new(features, outputs, *config)?))
            }
            EsnLearner::Lms(config) => {
                Accumulator::Online(Box::new(Lms::new(features, outputs, *config)?))
            }
        })
    }

    /// Whether rows are learned one by one (so their order is the learner's order).
    pub(super) fn is_online(&self) -> bool {
        matches!(self, Accumulator::Online(_))
    }

    /// The harvesting thread's share (Gram rows `0..head_rows`, none for an online
    /// learner) and the consumer's.
    pub(super) fn sides(&mut self, head_rows: usize) -> (Option<GramPart<'_>>, Consumer<'_>) {
        match self {
            Accumulator::Sums(stream, _) => {
                let (head, tail) = stream.split(head_rows);
                (Some(head), Consumer::Sums(tail))
            }
            Accumulator::Online(trainer) => (None, Consumer::Online(trainer.as_mut())),
        }
    }

    /// The fitted readout.
    pub(super) fn readout(self) -> Result<Readout> {
        match self {
            Accumulator::Sums(stream, ridge) => stream.solve(&ridge),
            Accumulator::Online(trainer) => trainer.readout(),
        }
    }
}

impl Consumer<'_> {
    /// Whether absorbing a block runs jobs on rayon's pool (several Gram parts).
    pub(super) fn uses_rayon(&self) -> bool {
        matches!(self, Consumer::Sums(part) if part.parts() > 1)
    }

    /// Absorbs a block of rows (row-major) and their targets, in order.
    pub(super) fn absorb(&mut self, rows: &[f64], targets: &[f64]) -> Result<()> {
        match self {
            Consumer::Sums(part) => part.push(rows, targets),
            Consumer::Online(trainer) => trainer.train_batch(rows, targets),
        }
    }
}
