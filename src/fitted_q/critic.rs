//! [`Critic`]: which readout learner fits the agent's Q-function.

use crate::readout::{Lms, LmsConfig, Rls, RlsConfig, Trainer};
use crate::{Readout, Result};

/// How the critic's readout is learned from the labelled samples.
///
/// An enum in [`FittedQConfig`](crate::FittedQConfig) rather than a type parameter of
/// [`FittedQ`](crate::FittedQ): configs, [`TrainedAgent`](crate::TrainedAgent)s and saved
/// files keep one type whatever the learner (a config saved before this field existed
/// loads as [`Batch`](Self::Batch)), and the choice can be made at run time, e.g. from a
/// command line. The learners themselves are the [`Trainer`] implementations of
/// [`readout`](crate::readout).
///
/// | variant | when samples enter | how old samples leave | cost per refit |
/// |---|---|---|---|
/// | `Batch` (default, the paper) | at each refit, through the sliding-window accumulator | exactly, `window` decisions later | O(new · n²) + one O(n³) solve |
/// | `Rls(config)` | at each refit, one RLS update each | by the forgetting factor: weight λᵗ after t samples | O(new · n²), no solve |
/// | `Lms(config)` | at each refit, one LMS step each | by the finite step size | O(new · n) |
///
/// RLS cannot remove a sample, so with an online critic the `window`, `eviction` and
/// `rebuild_every` fields have no effect (nor do `ridge` and `refit_threads`): the
/// forgetting factor takes the window's place, with memory ≈ 1 / (1 − λ) samples, and
/// samples are dropped once absorbed. The readout still changes only at refits (every
/// `retrain_every` decisions), on the samples labelled since the last one.
///
/// ```
/// use resq::fitted_q::Critic;
/// use resq::readout::RlsConfig;
/// use resq::{FittedQ, FittedQConfig, ReservoirConfig};
/// # let (_, mut env) = resq_doc_support::doc_agent();
/// let config = FittedQConfig {
///     reservoir: ReservoirConfig { units: 30, inputs: 3, ..ReservoirConfig::paper() },
///     critic: Critic::Rls(RlsConfig { forgetting: 0.999, ..Default::default() }),
///     retrain_every: 100,
///     horizon: 10,
///     ..FittedQConfig::paper()
/// };
/// let mut agent = FittedQ::new(config, &env)?;
/// agent.run(&mut env, 500, &mut ())?;
/// assert_eq!(agent.window_samples(), 0); // absorbed, not kept
/// assert!(agent.readout().weights().iter().any(|&w| w != 0.0));
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub enum Critic {
    /// Batch ridge regression on the sliding window, with the config's `ridge`.
    #[default]
    Batch,
    /// Recursive least squares ([`Rls`]).
    Rls(RlsConfig),
    /// Least mean squares ([`Lms`]).
    Lms(LmsConfig),
}

impl Critic {
    /// Checks the learner's configuration.
    ///
    /// # Errors
    /// As [`RlsConfig::validate`] / [`LmsConfig::validate`].
    ///
    /// ```
    /// use resq::fitted_q::Critic;
    /// let bad = Critic::Rls(resq::readout::RlsConfig { forgetting: 0.0, ..Default::default() });
    /// assert!(bad.validate().is_err());
    /// ```
    pub fn validate(&self) -> Result<()> {
        match self {
            Critic::Batch => Ok(()),
            Critic::Rls(config) => config.validate(),
            Critic::Lms(config) => config.validate(),
        }
    }
}

/// The running online learner of an agent whose critic is not [`Critic::Batch`].
#[derive(Debug, Clone)]
pub(crate) enum OnlineCritic {
    Rls(Rls),
    Lms(Lms),
}

impl OnlineCritic {
    /// `None` for the batch critic.
    pub(crate) fn new(critic: &Critic, units: usize) -> Result<Option<Self>> {
        Ok(match critic {
            Critic::Batch => None,
            Critic::Rls(config) => Some(OnlineCritic::Rls(Rls::new(units, 1, *config)?)),
            Critic::Lms(config) => Some(OnlineCritic::Lms(Lms::new(units, 1, *config)?)),
        })
    }

    pub(crate) fn trainer(&mut self) -> &mut dyn Trainer {
        match self {
            OnlineCritic::Rls(rls) => rls,
            OnlineCritic::Lms(lms) => lms,
        }
    }

    pub(crate) fn samples(&self) -> u64 {
        match self {
            OnlineCritic::Rls(rls) => rls.samples(),
            OnlineCritic::Lms(lms) => lms.samples(),
        }
    }

    pub(crate) fn readout(&self) -> Result<Readout> {
        match self {
            OnlineCritic::Rls(rls) => rls.readout(),
            OnlineCritic::Lms(lms) => lms.readout(),
        }
    }
}

#[cfg(all(test, feature = "serde"))]
mod tests {
    use super::*;
    use crate::FittedQConfig;

    #[test]
    fn configs_saved_without_a_critic_or_topology_load_as_before() {
        let paper = FittedQConfig::paper();
        let mut json = serde_json::to_value(&paper).unwrap();
        json.as_object_mut().unwrap().remove("critic");
        let reservoir = json["reservoir"].as_object_mut().unwrap();
        assert!(reservoir.remove("topology").is_some());
        let loaded: FittedQConfig = serde_json::from_value(json).unwrap();
        assert_eq!(loaded, paper);
        assert_eq!(loaded.critic, Critic::Batch);
        let rls = FittedQConfig {
            critic: Critic::Rls(RlsConfig::default()),
            ..paper
        };
        let text = serde_json::to_string(&rls).unwrap();
        assert_eq!(serde_json::from_str::<FittedQConfig>(&text).unwrap(), rls);
    }
}
