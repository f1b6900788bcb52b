//! Reports from a running agent: the [`Observer`] trait and what it receives.
//!
//! The library never prints. Progress bars, logs and CSV files are the observer's
//! business; every hook has a no-op default and may stop the run by returning
//! [`ControlFlow::Break`].

use std::ops::ControlFlow;
use std::time::Duration;

use crate::Status;

/// Receives reports while [`FittedQ`](crate::FittedQ) runs. Every method has a no-op
/// default; returning `ControlFlow::Break(())` stops the run cleanly after the current
/// decision (the agent stays consistent and can be run again).
///
/// `()` is the observer that watches nothing.
///
/// ```
/// use std::ops::ControlFlow;
/// use resq::{Observer};
/// use resq::fitted_q::EpisodeReport;
///
/// /// Stops after the first success.
/// struct UntilSuccess { episodes: u64 }
/// impl Observer for UntilSuccess {
///     fn episode_ended(&mut self, report: &EpisodeReport) -> ControlFlow<()> {
///         self.episodes += 1;
///         if report.status.is_success() { ControlFlow::Break(()) } else { ControlFlow::Continue(()) }
///     }
/// }
/// # let _ = UntilSuccess { episodes: 0 };
/// ```
pub trait Observer {
    /// After every decision (cheap: called in the hot loop).
    fn decision(&mut self, report: &DecisionReport) -> ControlFlow<()> {
        let _ = report;
        ControlFlow::Continue(())
    }

    /// After an episode ended (terminated or truncated) and its samples were labelled.
    fn episode_ended(&mut self, report: &EpisodeReport) -> ControlFlow<()> {
        let _ = report;
        ControlFlow::Continue(())
    }

    /// After the readout was refitted.
    fn refit_done(&mut self, report: &RefitReport) -> ControlFlow<()> {
        let _ = report;
        ControlFlow::Continue(())
    }

    /// When the ε schedule moves to a new value.
    fn epsilon_changed(&mut self, report: &EpsilonChange) -> ControlFlow<()> {
        let _ = report;
        ControlFlow::Continue(())
    }
}

impl Observer for () {}

impl<O: Observer + ?Sized> Observer for &mut O {
    fn decision(&mut self, report: &DecisionReport) -> ControlFlow<()> {
        (**self).decision(report)
    }
    fn episode_ended(&mut self, report: &EpisodeReport) -> ControlFlow<()> {
        (**self).episode_ended(report)
    }
    fn refit_done(&mut self, report: &RefitReport) -> ControlFlow<()> {
        (**self).refit_done(report)
    }
    fn epsilon_changed(&mut self, report: &EpsilonChange) -> ControlFlow<()> {
        (**self).epsilon_changed(report)
    }
}

/// How a decision was made.
///
/// ```
/// assert_ne!(resq::fitted_q::DecisionKind::Greedy, resq::fitted_q::DecisionKind::Forced);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum DecisionKind {
    /// Only one action was allowed: executed, not learned from.
    Forced,
    /// A uniformly random allowed action (probability ε).
    Exploratory,
    /// The action with the highest Q value.
    Greedy,
}

/// One decision, as reported to [`Observer::decision`].
///
/// ```
/// use std::ops::ControlFlow;
/// use resq::fitted_q::DecisionReport;
/// # let (mut agent, mut env) = resq_doc_support::doc_agent();
/// struct Last(Option<DecisionReport>);
/// impl resq::Observer for Last {
///     fn decision(&mut self, r: &DecisionReport) -> ControlFlow<()> {
///         self.0 = Some(*r);
///         ControlFlow::Continue(())
///     }
/// }
/// let mut last = Last(None);
/// agent.run(&mut env, 10, &mut last)?;
/// let r = last.0.unwrap();
/// assert_eq!(r.decision, agent.decisions() - 1);
/// assert!(r.action < 3);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct DecisionReport {
    /// Global decision index (0-based, over the agent's lifetime).
    pub decision: u64,
    /// Index of the decision within its episode.
    pub episode_step: usize,
    /// The executed action.
    pub action: usize,
    /// How it was chosen.
    pub kind: DecisionKind,
    /// The reward it earned.
    pub reward: f64,
    /// The environment's status after it.
    pub status: Status,
    /// ε in force for it.
    pub epsilon: f64,
}

/// A finished episode.
///
/// ```
/// # let (agent, mut env) = resq_doc_support::doc_agent();
/// let evaluation = agent.policy().evaluate(&mut env, 2, &mut resq::seeded_rng(0))?;
/// let r = &evaluation.episodes[0];
/// assert!(r.length > 0 && r.total_reward <= 0.0);
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub struct EpisodeReport {
    /// Episode index (0-based, over the agent's lifetime; evaluations count their own).
    pub episode: u64,
    /// Global index of its first decision.
    pub start_decision: u64,
    /// Number of decisions, forced ones included.
    pub length: usize,
    /// Sum of its rewards (undiscounted).
    pub total_reward: f64,
    /// How it ended.
    pub status: Status,
    /// How many of its decisions became training samples.
    pub samples: usize,
}

/// A refit of the readout.
///
/// ```
/// use std::ops::ControlFlow;
/// use resq::fitted_q::RefitReport;
/// # let (mut agent, mut env) = resq_doc_support::doc_agent(); // refits every 100 decisions
/// struct Refits(Vec<RefitReport>);
/// impl resq::Observer for Refits {
///     fn refit_done(&mut self, r: &RefitReport) -> ControlFlow<()> {
///         self.0.push(*r);
///         ControlFlow::Continue(())
///     }
/// }
/// let mut refits = Refits(Vec::new());
/// agent.run(&mut env, 200, &mut refits)?;
/// assert_eq!(refits.0.len(), 2);
/// assert!(refits.0.iter().all(|r| r.samples > 0 && r.decision % 100 == 0));
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct RefitReport {
    /// Decisions made when the refit ran.
    pub decision: u64,
    /// Samples in the window the readout was fitted on.
    pub samples: usize,
    /// Newly labelled samples added since the previous refit.
    pub added: usize,
    /// Samples that fell out of the window since the previous refit.
    pub removed: usize,
    /// Mean squared error of the *previous* readout on the newly added samples: how well
    /// the old Q function predicted the returns the agent then observed (`NaN` if none
    /// were added).
    pub new_sample_mse: f64,
    /// Wall time of the refit (accumulator update and solve).
    pub elapsed: Duration,
}

/// The ε schedule moved to a new phase.
///
/// ```
/// use std::ops::ControlFlow;
/// use resq::fitted_q::EpsilonChange;
/// use resq::{EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig};
/// let mut env = resq_doc_support::DocCorridor::default();
/// let config = FittedQConfig {
///     reservoir: ReservoirConfig { units: 20, ..ReservoirConfig::paper() },
///     epsilon: EpsilonSchedule::new(vec![0.9, 0.8], vec![50, 100])?,
///     retrain_every: 50,
///     window: 500,
///     ..FittedQConfig::paper()
/// };
/// struct Changes(Vec<EpsilonChange>);
/// impl resq::Observer for Changes {
///     fn epsilon_changed(&mut self, c: &EpsilonChange) -> ControlFlow<()> {
///         self.0.push(*c);
///         ControlFlow::Continue(())
///     }
/// }
/// let mut changes = Changes(Vec::new());
/// FittedQ::new(config, &env)?.run(&mut env, 80, &mut changes)?;
/// let c = changes.0[0];
/// assert_eq!((c.decision, c.from, c.to), (50, 0.9, 0.8));
/// # Ok::<(), resq::Error>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub struct EpsilonChange {
    /// The first decision made with the new value.
    pub decision: u64,
    /// The previous ε.
    pub from: f64,
    /// The new ε.
    pub to: f64,
}

/// Why a run stopped.
///
/// ```
/// assert_ne!(resq::fitted_q::StopReason::Completed, resq::fitted_q::StopReason::Observer);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[non_exhaustive]
pub enum StopReason {
    /// The requested number of decisions (or the episode, for `run_episode`) was done.
    #[default]
    Completed,
    /// An observer returned `ControlFlow::Break`.
    Observer,
}

/// What a call to [`FittedQ::run`](crate::FittedQ::run) did.
///
/// Everything but `timings` is a deterministic function of the seed and the environment.
///
/// ```
/// let s = resq::fitted_q::RunSummary::default();
/// assert_eq!(s.decisions, 0);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct RunSummary {
    /// Why it stopped.
    pub stop: StopReason,
    /// Decisions made in this run.
    pub decisions: u64,
    /// Episodes finished in this run.
    pub episodes: u64,
    /// Of which successful.
    pub successes: u64,
    /// Greedy decisions (learning samples) in this run.
    pub greedy: u64,
    /// Exploratory decisions in this run.
    pub exploratory: u64,
    /// Forced decisions in this run.
    pub forced: u64,
    /// Refits in this run.
    pub refits: u64,
    /// Samples in the window at the end.
    pub window_samples: usize,
    /// Wall-clock timings (not deterministic).
    pub timings: Timings,
}

/// Wall-clock timings of a run.
///
/// ```
/// assert_eq!(resq::fitted_q::Timings::default().total, std::time::Duration::ZERO);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[non_exhaustive]
pub struct Timings {
    /// Whole run.
    pub total: Duration,
    /// Spent refitting the readout.
    pub refit: Duration,
}
