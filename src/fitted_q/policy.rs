//! Acting greedily: [`Policy`] (borrowed), [`Evaluation`], and the saveable
//! [`TrainedAgent`].

use rand::{Rng, RngExt};

use super::{ActionEncoding, DecisionKind, EpisodeReport, FittedQConfig};
use crate::{
    ActionMask, Candidates, Environment, Error, Readout, Reservoir, Result, State, Status,
};

/// A greedy policy: a reservoir, a readout and the way actions are encoded. Borrowed from
/// a [`FittedQ`](crate::FittedQ) ([`FittedQ::policy`](crate::FittedQ::policy)) or a [`TrainedAgent`] ([`TrainedAgent::policy`]);
/// used for evaluation (ε = 0, no learning).
#[derive(Debug, Clone, Copy)]
pub struct Policy<'a> {
    pub(super) reservoir: &'a Reservoir,
    pub(super) readout: &'a Readout,
    pub(super) actions: &'a ActionEncoding,
}

/// Buffers for one decision; reused, so deciding allocates nothing after warm-up.
#[derive(Debug, Clone, Default)]
pub(super) struct Scratch {
    input: Vec<f64>,
    varied: Vec<usize>,
    alternatives: Vec<f64>,
    allowed: Vec<usize>,
    best: Vec<usize>,
    candidates: Candidates,
}

impl Scratch {
    pub(super) fn new(observation_dim: usize, actions: &ActionEncoding) -> Self {
        let width = actions.width();
        Scratch {
            input: vec![0.0; observation_dim + width],
            varied: (observation_dim..observation_dim + width).collect(),
            ..Scratch::default()
        }
    }

    /// The reservoir inputs that encode the action (the candidates vary them).
    pub(super) fn action_inputs(&self) -> &[usize] {
        &self.varied
    }

    pub(super) fn observation_mut(&mut self) -> &mut [f64] {
        let dim = self.input.len() - self.varied.len();
        &mut self.input[..dim]
    }
}

/// An error an environment reports when it breaks the trait's contract.
#[derive(Debug)]
struct ContractViolation(String);

impl std::fmt::Display for ContractViolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ContractViolation {}

pub(super) fn env_error<E: std::error::Error + Send + Sync + 'static>(e: E) -> Error {
    Error::Environment(Box::new(e))
}

impl<'a> Policy<'a> {
    /// Chooses an action for the current observation (already in `scratch.input`), drives
    /// the reservoir with it, and returns it with how it was chosen.
    ///
    /// `epsilon` is the exploration probability; greedy ties are broken uniformly.
    pub(super) fn decide(
        &self,
        state: &mut State,
        mask: ActionMask,
        epsilon: f64,
        rng: &mut dyn Rng,
        scratch: &mut Scratch,
    ) -> Result<(usize, DecisionKind)> {
        let n_actions = self.actions.num_actions();
        scratch.allowed.clear();
        scratch
            .allowed
            .extend(mask.iter().take_while(|&a| a < n_actions));
        if scratch.allowed.len() != mask.count() || mask.is_empty() {
            return Err(env_error(ContractViolation(format!(
                "allowed actions {:?} must be a non-empty subset of 0..{n_actions}",
                mask.iter().collect::<Vec<_>>()
            ))));
        }
        let width = self.actions.width();
        let (action, kind) = if scratch.allowed.len() == 1 {
            (scratch.allowed[0], DecisionKind::Forced)
        } else if epsilon > 0.0 && rng.random::<f64>() < epsilon {
            let pick = rng.random_range(0..scratch.allowed.len());
            (scratch.allowed[pick], DecisionKind::Exploratory)
        } else {
            (usize::MAX, DecisionKind::Greedy)
        };
        // Greedy decisions need every allowed action's next state; the others only the
        // executed one's. Either way: one recurrent product.
        let greedy = kind == DecisionKind::Greedy;
        let candidates: &[usize] = if greedy {
            &scratch.allowed
        } else {
            std::slice::from_ref(&action)
        };
        scratch.alternatives.resize(candidates.len() * width, 0.0);
        for (row, &a) in scratch.alternatives.chunks_exact_mut(width).zip(candidates) {
            self.actions.write(a, row);
        }
        // The observation is the environment's: NaN there is its error. The checked
        // candidates then bound the input and the state (a huge observation, or a linear
        // reservoir that diverges, is OutOfRange, never a NaN state).
        let observation_dim = scratch.input.len() - width;
        crate::error::check_finite("observation", &scratch.input[..observation_dim])?;
        self.reservoir.candidates(
            state,
            &scratch.input,
            &scratch.varied,
            &scratch.alternatives,
            &mut scratch.candidates,
        )?;
        let (chosen, action) = if greedy {
            let best = self.best_candidate(rng, scratch)?;
            (best, scratch.allowed[best])
        } else {
            (0, action)
        };
        scratch.candidates.commit(chosen, state);
        Ok((action, kind))
    }

    /// Index of the highest-scoring candidate, ties broken uniformly at random; an error
    /// if a score is not finite (finite weights whose weighted sum overflows), which would
    /// make the choice meaningless.
    fn best_candidate(&self, rng: &mut dyn Rng, scratch: &mut Scratch) -> Result<usize> {
        let mut best_score = f64::NEG_INFINITY;
        scratch.best.clear();
        for i in 0..scratch.candidates.len() {
            let q = self.readout.score(0, scratch.candidates.state(i));
            if !q.is_finite() {
                return Err(Error::NotFinite {
                    what: "Q score (the readout's weighted sum overflows; index = the candidate)",
                    index: i,
                });
            }
            if q > best_score {
                best_score = q;
                scratch.best.clear();
                scratch.best.push(i);
            } else if q == best_score {
                scratch.best.push(i);
            }
        }
        Ok(match scratch.best.len() {
            1 => scratch.best[0],
            n => scratch.best[rng.random_range(0..n)], // n ≥ 1: every score is finite
        })
    }

    /// Runs one greedy episode (ε = 0, no learning) and returns its report; if `states`
    /// is given, the reservoir state after every decision is appended to it (row-major,
    /// `units` per decision).
    ///
    /// # Errors
    ///
    /// Environment errors, and dimension errors if `env` does not fit the policy.
    ///
    /// ```
    /// # use resq::*;
    /// # let (agent, mut env) = resq_doc_support::doc_agent();
    /// let mut rng = resq::seeded_rng(1);
    /// let mut states = Vec::new();
    /// let report = agent.policy().episode(&mut env, &mut rng, Some(&mut states)).unwrap();
    /// assert_eq!(states.len(), report.length * agent.reservoir().units());
    /// ```
    pub fn episode<E: Environment + ?Sized>(
        &self,
        env: &mut E,
        rng: &mut dyn Rng,
        mut states: Option<&mut Vec<f64>>,
    ) -> Result<EpisodeReport> {
        check_env_fits(self.reservoir, self.actions, env)?;
        let mut scratch = Scratch::new(env.observation_dim(), self.actions);
        let mut state = State::zeros(self.reservoir.units());
        env.reset(rng, scratch.observation_mut())
            .map_err(env_error)?;
        let mut report = EpisodeReport {
            episode: 0,
            start_decision: 0,
            length: 0,
            total_reward: 0.0,
            status: Status::Running,
            samples: 0,
        };
        while !report.status.is_done() {
            let mask = env.allowed_actions();
            let (action, _) = self.decide(&mut state, mask, 0.0, rng, &mut scratch)?;
            if let Some(states) = states.as_deref_mut() {
                states.extend_from_slice(state.as_slice());
            }
            let step = env
                .step(action, rng, scratch.observation_mut())
                .map_err(env_error)?;
            crate::error::check_finite("reward", &[step.reward])?;
            report.length += 1;
            report.total_reward += step.reward;
            report.status = step.status;
        }
        Ok(report)
    }

    /// Evaluates the policy over `episodes` greedy episodes.
    ///
    /// # Errors
    ///
    /// As [`episode`](Self::episode).
    ///
    /// ```
    /// # let (agent, mut env) = resq_doc_support::doc_agent();
    /// let eval = agent.policy().evaluate(&mut env, 10, &mut resq::seeded_rng(3)).unwrap();
    /// assert_eq!(eval.episodes.len(), 10);
    /// assert!((0.0..=1.0).contains(&eval.success_rate()));
    /// ```
    pub fn evaluate<E: Environment + ?Sized>(
        &self,
        env: &mut E,
        episodes: usize,
        rng: &mut dyn Rng,
    ) -> Result<Evaluation> {
        let mut reports = crate::memory::try_with_capacity::<EpisodeReport>(
            "evaluation reports",
            episodes as u128,
        )?;
        for i in 0..episodes {
            let mut report = self.episode(env, rng, None)?;
            report.episode = i as u64;
            reports.push(report);
        }
        Ok(Evaluation { episodes: reports })
    }
}

/// The result of a greedy evaluation.
///
/// ```
/// let e = resq::Evaluation { episodes: vec![] };
/// assert!(e.success_rate().is_nan());
/// ```
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Evaluation {
    /// One report per episode.
    pub episodes: Vec<EpisodeReport>,
}

impl Evaluation {
    /// Fraction of successful episodes (`NaN` if there were none).
    ///
    /// ```
    /// let e = resq::Evaluation { episodes: vec![] };
    /// assert!(e.success_rate().is_nan());
    /// ```
    pub fn success_rate(&self) -> f64 {
        let wins = self
            .episodes
            .iter()
            .filter(|e| e.status.is_success())
            .count();
        wins as f64 / self.episodes.len() as f64
    }

    /// Mean episode length in decisions (`NaN` if there were none).
    ///
    /// ```
    /// assert!(resq::Evaluation::default().mean_length().is_nan());
    /// ```
    pub fn mean_length(&self) -> f64 {
        let total: usize = self.episodes.iter().map(|e| e.length).sum();
        total as f64 / self.episodes.len() as f64
    }
}

pub(super) fn check_env_fits<E: Environment + ?Sized>(
    reservoir: &Reservoir,
    actions: &ActionEncoding,
    env: &E,
) -> Result<()> {
    crate::error::check_len(
        "reservoir inputs (observation dim + action width)",
        env.observation_dim() + actions.width(),
        reservoir.inputs(),
    )?;
    crate::error::check_len(
        "number of actions",
        env.num_actions(),
        actions.num_actions(),
    )
}

/// A trained agent: what is needed to act greedily, and to save and load
/// ([`resq::io`](crate::io); loading validates each part and that they fit together).
///
/// ```
/// # let (agent, mut env) = resq_doc_support::doc_agent();
/// let trained = agent.trained();
/// let json = resq::io::to_json_string(&trained).unwrap();
/// let loaded: resq::TrainedAgent = resq::io::from_json_str(&json).unwrap();
/// let a = trained.policy().evaluate(&mut env, 3, &mut resq::seeded_rng(9)).unwrap();
/// let b = loaded.policy().evaluate(&mut env, 3, &mut resq::seeded_rng(9)).unwrap();
/// assert_eq!(a, b);
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "TrainedAgentData"))]
pub struct TrainedAgent {
    pub(super) config: FittedQConfig,
    pub(super) reservoir: Reservoir,
    pub(super) readout: Readout,
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainedAgentData {
    // Validated by `TrainedAgent::new`, whose errors name the agent.
    #[serde(deserialize_with = "FittedQConfig::deserialize")]
    config: FittedQConfig,
    reservoir: Reservoir,
    /// Converted after parsing, to know whether it stored a checksum.
    readout: crate::readout::ReadoutMirror,
    /// FNV-1a hash ([`TrainedAgent::checksum`]); absent in files written before
    /// checksums existed (whose readout has none either), which load without it.
    #[serde(default)]
    checksum: Option<u64>,
}

/// The stored form, borrowed (saving copies nothing).
#[cfg(feature = "serde")]
#[derive(serde::Serialize)]
struct StoredAgent<'a> {
    config: &'a FittedQConfig,
    reservoir: &'a Reservoir,
    readout: &'a Readout,
    /// Always `Some`: the loading side's type, so that formats that are not
    /// self-describing (postcard, bincode) read back what was written.
    checksum: Option<u64>,
}

#[cfg(feature = "serde")]
impl serde::Serialize for TrainedAgent {
    fn serialize<S: serde::Serializer>(
        &self,
        serializer: S,
    ) -> std::result::Result<S::Ok, S::Error> {
        StoredAgent {
            config: &self.config,
            reservoir: &self.reservoir,
            readout: &self.readout,
            checksum: Some(self.checksum()),
        }
        .serialize(serializer)
    }
}

#[cfg(feature = "serde")]
impl TryFrom<TrainedAgentData> for TrainedAgent {
    type Error = Error;
    fn try_from(d: TrainedAgentData) -> Result<Self> {
        const WHAT: &str = "trained agent";
        let readout_has_checksum = d.readout.has_checksum();
        let readout = Readout::try_from(d.readout)?;
        let agent = TrainedAgent::new(d.config, d.reservoir, readout)
            .map_err(|e| crate::io::rejected(WHAT, e))?;
        let covers = "the actions, reservoir and readout";
        let computed = agent.checksum();
        crate::checksum::verify_whole(WHAT, d.checksum, readout_has_checksum, computed, covers)?;
        Ok(agent)
    }
}

#[cfg(feature = "serde")]
impl TrainedAgent {
    /// FNV-1a over what decides the greedy policy beyond its parts' own checksums: the
    /// action encoding and the reservoir's and the readout's hashes (so that a part from
    /// another agent of the same shape is caught). The learning settings (ε schedule,
    /// window, ridge, …) are left out: the policy does not read them.
    fn checksum(&self) -> u64 {
        let mut hash = crate::checksum::Fnv1a::new();
        match &self.config.actions {
            ActionEncoding::Scalar(values) => {
                hash.words([0, values.len() as u64]);
                hash.floats(values);
            }
            ActionEncoding::OneHot(n) => hash.words([1, *n as u64]),
        }
        hash.words([self.reservoir.dynamics_checksum(), self.readout.checksum()]);
        hash.finish()
    }
}

impl TrainedAgent {
    /// Assembles an agent, checking that the parts fit together.
    ///
    /// # Errors
    ///
    /// [`Error::InvalidModel`] if the readout does not read the reservoir's units with
    /// one output, or the reservoir's config differs from `config.reservoir`; validation
    /// errors of `config`.
    ///
    /// ```
    /// # let (agent, _env) = resq_doc_support::doc_agent();
    /// let t = agent.trained();
    /// let wrong = resq::Readout::zeros(3, 1);
    /// assert!(resq::TrainedAgent::new(t.config().clone(), t.reservoir().clone(), wrong).is_err());
    /// ```
    pub fn new(config: FittedQConfig, reservoir: Reservoir, readout: Readout) -> Result<Self> {
        config.validate()?;
        if reservoir.config() != &config.reservoir {
            return Err(crate::error::invalid_model(
                "trained agent",
                "reservoir.config",
                "equal to config.reservoir",
                "a different reservoir config",
            ));
        }
        if readout.n_features() != reservoir.units() || readout.n_outputs() != 1 {
            return Err(crate::error::invalid_model(
                "trained agent",
                "readout",
                format!(
                    "{} features → 1 output (the reservoir's units)",
                    reservoir.units()
                ),
                format!(
                    "{} features → {} outputs",
                    readout.n_features(),
                    readout.n_outputs()
                ),
            ));
        }
        Ok(TrainedAgent {
            config,
            reservoir,
            readout,
        })
    }

    /// The greedy policy.
    ///
    /// ```
    /// # let (agent, mut env) = resq_doc_support::doc_agent();
    /// let r = agent.trained().policy().episode(&mut env, &mut resq::seeded_rng(0), None).unwrap();
    /// assert!(r.status.is_done());
    /// ```
    pub fn policy(&self) -> Policy<'_> {
        Policy {
            reservoir: &self.reservoir,
            readout: &self.readout,
            actions: &self.config.actions,
        }
    }

    /// The configuration it was trained with.
    ///
    /// ```
    /// # let (agent, _env) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.trained().config().seed, agent.config().seed);
    /// ```
    pub fn config(&self) -> &FittedQConfig {
        &self.config
    }

    /// The reservoir.
    ///
    /// ```
    /// # let (agent, _env) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.trained().reservoir().units(), agent.reservoir().units());
    /// ```
    pub fn reservoir(&self) -> &Reservoir {
        &self.reservoir
    }

    /// The readout.
    ///
    /// ```
    /// # let (agent, _env) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.trained().readout().n_outputs(), 1);
    /// ```
    pub fn readout(&self) -> &Readout {
        &self.readout
    }
}
