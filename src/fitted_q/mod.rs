//! Fitted-Q / approximate policy iteration with a reservoir critic (paper Fig. 1, §2.1).
//!
//! An ε-greedy agent whose Q(s̃, a) is a [`Reservoir`] fed `[observation, action
//! encoding]` followed by a linear [`Readout`], retrained in batch from its own experience.
//! Per decision (DESIGN.md §3):
//!
//! 1. read the observation; 2. score every allowed action with one recurrent product
//!    ([`Reservoir::candidates`]); 3. with probability ε take a uniformly random allowed
//!    action instead; 4. commit the reservoir state of the executed action; 5. step the
//!    environment; 6. keep (state, reward) as a sample if the decision was greedy (not
//!    forced, not exploratory); 7. at episode end label the samples with h-step returns;
//!    8. every `retrain_every` decisions refit the readout on the samples of the last
//!    `window` decisions, through a sliding-window [`NormalEquations`] accumulator (cost
//!    O(new · n²) per refit, not O(window · n²)).

mod observe;
mod samples;
mod schedule;

use std::ops::ControlFlow;
use std::time::Instant;

use rand::{Rng, RngExt, SeedableRng};

pub use observe::{
    DecisionKind, DecisionReport, EpisodeReport, EpsilonChange, Observer, RefitReport, RunSummary,
    StopReason, Timings,
};
pub use samples::{AbsorbingReward, RewardExtension, WindowEviction, h_step_returns};
pub use schedule::EpsilonSchedule;

use samples::{EpisodeBuffer, SampleWindow};

use crate::{
    ActionMask, Candidates, Environment, Error, NormalEquations, Readout, Reservoir,
    ReservoirConfig, Result, Ridge, SeededRng, Solver, State, Status,
};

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

/// Configuration of a [`FittedQ`] agent. Public fields, [`Default`] = the paper (§3.2),
/// checked by [`validate`](Self::validate) (and by [`FittedQ::new`]).
///
/// | field | default (paper) | range | meaning |
/// |---|---|---|---|
/// | `reservoir` | [`ReservoirConfig::paper`] (n = 400, 10 inputs) | valid config | the critic's reservoir; `inputs` must be observation dim + action width |
/// | `ridge` | λ = 1e-4, intercept, Cholesky with pseudo-inverse fallback | valid [`Ridge`] | how the readout is fitted (see below) |
/// | `actions` | [`ActionEncoding::paper`] (−1, 0, +1) | ≥ 1 action | how actions enter the reservoir |
/// | `epsilon` | [`EpsilonSchedule::paper`] | values in [0, 1] | exploration probability per decision |
/// | `horizon` | 40 | ≥ 0 | h of the h-step return, eq. (4) (h + 1 rewards) |
/// | `discount` | 1.0 | [0, 1] | γ of eq. (4) |
/// | `retrain_every` | 1 500 | ≥ 1 | decisions between refits |
/// | `window` | 50 000 | ≥ 1 | refits use the samples of the last `window` decisions |
/// | `eviction` | [`WindowEviction::Batch`] | — | samples leave the window exactly on time, or in their refit batches (half the refit cost) |
/// | `learn_from_exploration` | `false` | bool | whether exploratory decisions are samples too (paper: no) |
/// | `absorbing` | [`AbsorbingReward::default`] | — | how rewards extend past an episode's end |
/// | `rebuild_every` | 100 | ≥ 0 | with `Sample` eviction, refits between exact rebuilds of the accumulator from the window (0 = never) |
/// | `seed` | 0 | any | seeds the reservoir, the exploration and the environment streams |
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
pub struct FittedQConfig {
    /// The critic's reservoir.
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
    /// Refits between exact rebuilds of the accumulator (0 = never).
    pub rebuild_every: u64,
    /// Master seed.
    pub seed: u64,
}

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
            },
            actions: ActionEncoding::paper(),
            epsilon: EpsilonSchedule::paper(),
            horizon: 40,
            discount: 1.0,
            retrain_every: 1_500,
            window: 50_000,
            eviction: WindowEviction::Batch,
            learn_from_exploration: false,
            absorbing: AbsorbingReward::default(),
            rebuild_every: 100,
            seed: 0,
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
    /// ```
    pub fn validate(&self) -> Result<()> {
        self.reservoir.validate()?;
        self.ridge.validate()?;
        self.actions.validate()?;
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
        if self.window == 0 {
            return Err(Error::InvalidParameter {
                name: "window",
                value: "0".into(),
                expected: "at least 1 decision",
            });
        }
        let batches = self.window.div_ceil(self.retrain_every) + 1;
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

/// A greedy policy: a reservoir, a readout and the way actions are encoded. Borrowed from
/// a [`FittedQ`] ([`FittedQ::policy`]) or a [`TrainedAgent`] ([`TrainedAgent::policy`]);
/// used for evaluation (ε = 0, no learning).
#[derive(Debug, Clone, Copy)]
pub struct Policy<'a> {
    reservoir: &'a Reservoir,
    readout: &'a Readout,
    actions: &'a ActionEncoding,
}

/// Buffers for one decision; reused, so deciding allocates nothing after warm-up.
#[derive(Debug, Clone, Default)]
struct Scratch {
    input: Vec<f64>,
    varied: Vec<usize>,
    alternatives: Vec<f64>,
    allowed: Vec<usize>,
    best: Vec<usize>,
    candidates: Candidates,
}

impl Scratch {
    fn new(observation_dim: usize, actions: &ActionEncoding) -> Self {
        let width = actions.width();
        Scratch {
            input: vec![0.0; observation_dim + width],
            varied: (observation_dim..observation_dim + width).collect(),
            ..Scratch::default()
        }
    }

    fn observation_mut(&mut self) -> &mut [f64] {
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

fn env_error<E: std::error::Error + Send + Sync + 'static>(e: E) -> Error {
    Error::Environment(Box::new(e))
}

impl<'a> Policy<'a> {
    /// Chooses an action for the current observation (already in `scratch.input`), drives
    /// the reservoir with it, and returns it with how it was chosen.
    ///
    /// `epsilon` is the exploration probability; greedy ties are broken uniformly.
    fn decide(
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
        let chosen = if kind == DecisionKind::Greedy {
            scratch
                .alternatives
                .resize(scratch.allowed.len() * width, 0.0);
            for (i, &a) in scratch.allowed.iter().enumerate() {
                self.actions
                    .write(a, &mut scratch.alternatives[i * width..(i + 1) * width]);
            }
            self.reservoir.candidates(
                state,
                &scratch.input,
                &scratch.varied,
                &scratch.alternatives,
                &mut scratch.candidates,
            )?;
            self.best_candidate(rng, scratch)
        } else {
            scratch.alternatives.resize(width, 0.0);
            self.actions.write(action, &mut scratch.alternatives);
            self.reservoir.candidates(
                state,
                &scratch.input,
                &scratch.varied,
                &scratch.alternatives,
                &mut scratch.candidates,
            )?;
            0
        };
        scratch.candidates.commit(chosen, state);
        let action = if kind == DecisionKind::Greedy {
            scratch.allowed[chosen]
        } else {
            action
        };
        Ok((action, kind))
    }

    /// Index of the highest-scoring candidate, ties broken uniformly at random.
    fn best_candidate(&self, rng: &mut dyn Rng, scratch: &mut Scratch) -> usize {
        let mut best_score = f64::NEG_INFINITY;
        scratch.best.clear();
        for i in 0..scratch.candidates.len() {
            let q = self.readout.score(0, scratch.candidates.state(i));
            if q > best_score {
                best_score = q;
                scratch.best.clear();
                scratch.best.push(i);
            } else if q == best_score {
                scratch.best.push(i);
            }
        }
        match scratch.best.len() {
            0 => 0, // every score NaN: cannot happen with a validated readout
            1 => scratch.best[0],
            n => scratch.best[rng.random_range(0..n)],
        }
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
    /// # let (agent, mut env) = resq::fitted_q::doc_agent();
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
    /// # let (agent, mut env) = resq::fitted_q::doc_agent();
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
        let mut reports = Vec::with_capacity(episodes);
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

fn check_env_fits<E: Environment + ?Sized>(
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

/// A trained agent: what is needed to act greedily, and to save and load.
///
/// ```
/// # let (agent, mut env) = resq::fitted_q::doc_agent();
/// let trained = agent.trained();
/// let json = serde_json::to_string(&trained).unwrap();
/// let loaded: resq::TrainedAgent = serde_json::from_str(&json).unwrap();
/// let a = trained.policy().evaluate(&mut env, 3, &mut resq::seeded_rng(9)).unwrap();
/// let b = loaded.policy().evaluate(&mut env, 3, &mut resq::seeded_rng(9)).unwrap();
/// assert_eq!(a, b);
/// ```
#[derive(Debug, Clone)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(try_from = "TrainedAgentData"))]
pub struct TrainedAgent {
    config: FittedQConfig,
    reservoir: Reservoir,
    readout: Readout,
}

#[cfg(feature = "serde")]
#[derive(serde::Deserialize)]
struct TrainedAgentData {
    config: FittedQConfig,
    reservoir: Reservoir,
    readout: Readout,
}

#[cfg(feature = "serde")]
impl TryFrom<TrainedAgentData> for TrainedAgent {
    type Error = Error;
    fn try_from(d: TrainedAgentData) -> Result<Self> {
        TrainedAgent::new(d.config, d.reservoir, d.readout)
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
    /// # let (agent, _env) = resq::fitted_q::doc_agent();
    /// let t = agent.trained();
    /// let wrong = resq::Readout::zeros(3, 1);
    /// assert!(resq::TrainedAgent::new(t.config().clone(), t.reservoir().clone(), wrong).is_err());
    /// ```
    pub fn new(config: FittedQConfig, reservoir: Reservoir, readout: Readout) -> Result<Self> {
        config.validate()?;
        if reservoir.config() != &config.reservoir {
            return Err(Error::InvalidModel {
                what: "trained agent",
                reason: "the reservoir was not built from config.reservoir".into(),
            });
        }
        if readout.n_features() != reservoir.units() || readout.n_outputs() != 1 {
            return Err(Error::InvalidModel {
                what: "trained agent",
                reason: format!(
                    "readout maps {} features to {} outputs; the critic needs {} → 1",
                    readout.n_features(),
                    readout.n_outputs(),
                    reservoir.units()
                ),
            });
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
    /// # let (agent, mut env) = resq::fitted_q::doc_agent();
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
    /// # let (agent, _env) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.trained().config().seed, agent.config().seed);
    /// ```
    pub fn config(&self) -> &FittedQConfig {
        &self.config
    }

    /// The reservoir.
    ///
    /// ```
    /// # let (agent, _env) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.trained().reservoir().units(), agent.reservoir().units());
    /// ```
    pub fn reservoir(&self) -> &Reservoir {
        &self.reservoir
    }

    /// The readout.
    ///
    /// ```
    /// # let (agent, _env) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.trained().readout().n_outputs(), 1);
    /// ```
    pub fn readout(&self) -> &Readout {
        &self.readout
    }
}

/// The learning agent. See the [module docs](self) for the loop it runs.
///
/// ```
/// use resq::{FittedQ, FittedQConfig, ReservoirConfig, EpsilonSchedule};
/// # let (_, mut env) = resq::fitted_q::doc_agent();
/// let config = FittedQConfig {
///     reservoir: ReservoirConfig { units: 30, inputs: 3, ..ReservoirConfig::paper() },
///     epsilon: EpsilonSchedule::constant(0.3).unwrap(),
///     retrain_every: 100,
///     window: 1_000,
///     horizon: 10,
///     ..FittedQConfig::paper()
/// };
/// let mut agent = FittedQ::new(config, &env).unwrap();
/// let summary = agent.run(&mut env, 1_000, &mut ()).unwrap();
/// assert_eq!(summary.decisions, 1_000);
/// assert_eq!(summary.refits, 10);
/// ```
#[derive(Debug)]
pub struct FittedQ {
    config: FittedQConfig,
    reservoir: Reservoir,
    readout: Readout,
    accumulator: NormalEquations,
    window: SampleWindow,
    episode: EpisodeBuffer,
    state: State,
    scratch: Scratch,
    rows: Vec<f64>,
    rng: SeededRng,
    env_rng: SeededRng,
    decisions: u64,
    episodes: u64,
    episode_active: bool,
    episode_start: u64,
    episode_reward: f64,
    refits: u64,
}

/// The most refit batches [`WindowEviction::Batch`] may keep (memory 8(n+1)² bytes each):
/// `window / retrain_every + 1` must not exceed it.
///
/// ```
/// use resq::{FittedQConfig, WindowEviction};
/// let too_many = FittedQConfig { retrain_every: 10, ..FittedQConfig::paper() }; // 5 001 batches
/// assert!(too_many.validate().is_err());
/// let exact = FittedQConfig { eviction: WindowEviction::Sample, ..too_many };
/// assert!(exact.validate().is_ok());
/// assert_eq!(resq::fitted_q::MAX_WINDOW_BATCHES, 256);
/// ```
pub const MAX_WINDOW_BATCHES: u64 = 256;

/// The RNG streams derived from the master seed (ChaCha8 streams of one key).
const RESERVOIR_STREAM: u64 = 0;
const AGENT_STREAM: u64 = 1;
const ENVIRONMENT_STREAM: u64 = 2;

fn stream(seed: u64, id: u64) -> SeededRng {
    let mut rng = SeededRng::seed_from_u64(seed);
    rng.set_stream(id);
    rng
}

impl FittedQ {
    /// A fresh agent for `env`: builds the reservoir from `config.seed`; the readout
    /// starts at zero (every action scores 0, so the first greedy choices are uniform).
    ///
    /// # Errors
    ///
    /// Validation errors of `config`; [`Error::DimensionMismatch`] if the reservoir's
    /// inputs are not `env.observation_dim()` + the action width, or the encoding's
    /// number of actions differs from the environment's.
    ///
    /// ```
    /// # let (_, env) = resq::fitted_q::doc_agent();
    /// let config = resq::FittedQConfig::paper(); // 10 inputs; the doc env has 2 + 1
    /// assert!(matches!(resq::FittedQ::new(config, &env), Err(resq::Error::DimensionMismatch { .. })));
    /// ```
    pub fn new<E: Environment + ?Sized>(config: FittedQConfig, env: &E) -> Result<Self> {
        config.validate()?;
        let reservoir = config
            .reservoir
            .build(&mut stream(config.seed, RESERVOIR_STREAM))?;
        check_env_fits(&reservoir, &config.actions, env)?;
        let units = reservoir.units();
        Ok(FittedQ {
            readout: Readout::zeros(units, 1),
            accumulator: NormalEquations::new(units, 1)?,
            window: SampleWindow::new(units),
            episode: EpisodeBuffer::default(),
            state: reservoir.zero_state(),
            scratch: Scratch::new(env.observation_dim(), &config.actions),
            rows: Vec::new(),
            rng: stream(config.seed, AGENT_STREAM),
            env_rng: stream(config.seed, ENVIRONMENT_STREAM),
            decisions: 0,
            episodes: 0,
            episode_active: false,
            episode_start: 0,
            episode_reward: 0.0,
            refits: 0,
            reservoir,
            config,
        })
    }

    /// The configuration.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.config().reservoir.units, agent.reservoir().units());
    /// ```
    pub fn config(&self) -> &FittedQConfig {
        &self.config
    }

    /// The critic's reservoir.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.reservoir().inputs(), 3);
    /// ```
    pub fn reservoir(&self) -> &Reservoir {
        &self.reservoir
    }

    /// The current readout (zero before the first refit).
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.readout().n_outputs(), 1);
    /// ```
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// The reservoir state after the last decision (zero at an episode's start).
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.state().len(), agent.reservoir().units());
    /// ```
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Decisions made so far (the ε schedule's clock).
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.decisions(), 300);
    /// ```
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// Episodes finished so far.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert!(agent.episodes() > 0);
    /// ```
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// ε for the next decision.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.epsilon(), 0.3);
    /// ```
    pub fn epsilon(&self) -> f64 {
        self.config.epsilon.epsilon(self.decisions)
    }

    /// Labelled samples currently in the window.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert!(agent.window_samples() > 0);
    /// ```
    pub fn window_samples(&self) -> usize {
        self.window.len()
    }

    /// The greedy policy of the current readout.
    ///
    /// ```
    /// # let (agent, mut env) = resq::fitted_q::doc_agent();
    /// let eval = agent.policy().evaluate(&mut env, 2, &mut resq::seeded_rng(0)).unwrap();
    /// assert_eq!(eval.episodes.len(), 2);
    /// ```
    pub fn policy(&self) -> Policy<'_> {
        Policy {
            reservoir: &self.reservoir,
            readout: &self.readout,
            actions: &self.config.actions,
        }
    }

    /// A copy of what acting greedily needs (config, reservoir, readout), for saving.
    ///
    /// ```
    /// # let (agent, _) = resq::fitted_q::doc_agent();
    /// assert_eq!(agent.trained().readout(), agent.readout());
    /// ```
    pub fn trained(&self) -> TrainedAgent {
        TrainedAgent {
            config: self.config.clone(),
            reservoir: self.reservoir.clone(),
            readout: self.readout.clone(),
        }
    }

    /// Makes one decision (starting an episode first if none is running) and, when due,
    /// finishes the episode and refits. Returns what happened and whether an observer
    /// asked to stop.
    ///
    /// # Errors
    ///
    /// Environment errors and non-finite observations or rewards: the decision did not
    /// happen, the episode in progress is abandoned and its samples dropped; the next call
    /// starts a new one. Solver errors of a refit due after this decision: the decision
    /// did happen (it is counted and the episode goes on), the window was updated, and the
    /// previous readout stays in force.
    ///
    /// ```
    /// # let (mut agent, mut env) = resq::fitted_q::doc_agent();
    /// let before = agent.decisions();
    /// let (report, _flow) = agent.step(&mut env, &mut ()).unwrap();
    /// assert_eq!(report.decision, before);
    /// assert_eq!(agent.decisions(), before + 1);
    /// ```
    pub fn step<E: Environment + ?Sized, O: Observer + ?Sized>(
        &mut self,
        env: &mut E,
        observer: &mut O,
    ) -> Result<(DecisionReport, ControlFlow<()>)> {
        let (report, mut flow) = match self.act(env, observer) {
            Ok(done) => done,
            Err(e) => {
                self.abandon_episode();
                return Err(e);
            }
        };
        if self.decisions.is_multiple_of(self.config.retrain_every) {
            flow = merge(flow, self.refit(observer)?);
        }
        Ok((report, flow))
    }

    fn abandon_episode(&mut self) {
        self.episode.clear();
        self.episode_active = false;
        self.state.reset();
    }

    fn start_episode<E: Environment + ?Sized>(&mut self, env: &mut E) -> Result<()> {
        self.state.reset();
        self.episode.clear();
        env.reset(&mut self.env_rng, self.scratch.observation_mut())
            .map_err(env_error)?;
        self.episode_active = true;
        self.episode_start = self.decisions;
        self.episode_reward = 0.0;
        Ok(())
    }

    /// One decision and its environment step, up to (not including) a due refit.
    fn act<E: Environment + ?Sized, O: Observer + ?Sized>(
        &mut self,
        env: &mut E,
        observer: &mut O,
    ) -> Result<(DecisionReport, ControlFlow<()>)> {
        if !self.episode_active {
            self.start_episode(env)?;
        }
        let decision = self.decisions;
        let epsilon = self.config.epsilon.epsilon(decision);
        let mask = env.allowed_actions();
        let policy = Policy {
            reservoir: &self.reservoir,
            readout: &self.readout,
            actions: &self.config.actions,
        };
        let (action, kind) = policy.decide(
            &mut self.state,
            mask,
            epsilon,
            &mut self.rng,
            &mut self.scratch,
        )?;
        let step = env
            .step(action, &mut self.env_rng, self.scratch.observation_mut())
            .map_err(env_error)?;
        crate::error::check_finite("reward", &[step.reward])?;

        let is_sample = match kind {
            DecisionKind::Greedy => true,
            DecisionKind::Exploratory => self.config.learn_from_exploration,
            DecisionKind::Forced => false,
        };
        let episode_step = self.episode.len();
        if is_sample {
            self.episode.push_sample(self.state.as_slice(), decision);
        }
        self.episode.push_reward(step.reward);
        self.episode_reward += step.reward;
        self.decisions += 1;

        let report = DecisionReport {
            decision,
            episode_step,
            action,
            kind,
            reward: step.reward,
            status: step.status,
            epsilon,
        };
        let mut flow = observer.decision(&report);
        if step.status.is_done() {
            flow = merge(flow, self.finish_episode(step.status, observer));
        }
        let next_epsilon = self.config.epsilon.epsilon(self.decisions);
        if next_epsilon != epsilon {
            flow = merge(
                flow,
                observer.epsilon_changed(&EpsilonChange {
                    decision: self.decisions,
                    from: epsilon,
                    to: next_epsilon,
                }),
            );
        }
        Ok((report, flow))
    }

    fn finish_episode<O: Observer + ?Sized>(
        &mut self,
        status: Status,
        observer: &mut O,
    ) -> ControlFlow<()> {
        let report = EpisodeReport {
            episode: self.episodes,
            start_decision: self.episode_start,
            length: self.episode.len(),
            total_reward: self.episode_reward,
            status,
            samples: self.episode.samples(),
        };
        self.episode.finish_into(
            &mut self.window,
            self.config.absorbing.for_status(status),
            self.config.horizon,
            self.config.discount,
        );
        self.episodes += 1;
        self.episode_active = false;
        observer.episode_ended(&report)
    }

    /// Refits the readout on the window's samples now (it also happens automatically
    /// every `retrain_every` decisions). Does nothing if the window holds no samples.
    ///
    /// # Errors
    ///
    /// Solver errors (e.g. [`Error::Singular`] with a Cholesky-only ridge and too few
    /// samples); the previous readout then stays in force.
    ///
    /// ```
    /// # let (mut agent, _) = resq::fitted_q::doc_agent();
    /// let flow = agent.refit(&mut ()).unwrap();
    /// assert!(flow.is_continue());
    /// ```
    pub fn refit<O: Observer + ?Sized>(&mut self, observer: &mut O) -> Result<ControlFlow<()>> {
        let started = Instant::now();
        let added = self.window.pending();
        let new_sample_mse = self.previous_readout_mse();
        let before = self.window.len();
        self.window.sync(
            &mut self.accumulator,
            self.decisions,
            self.config.window,
            self.config.eviction,
        )?;
        let removed = before - self.window.len();
        self.refits += 1;
        if self.config.rebuild_every > 0 && self.refits.is_multiple_of(self.config.rebuild_every) {
            self.window.rebuild(&mut self.accumulator)?;
        }
        if self.window.len() == 0 {
            return Ok(ControlFlow::Continue(()));
        }
        self.readout = self.accumulator.solve(&self.config.ridge)?;
        Ok(observer.refit_done(&RefitReport {
            decision: self.decisions,
            samples: self.window.len(),
            added,
            removed,
            new_sample_mse,
            elapsed: started.elapsed(),
        }))
    }

    /// MSE of the current readout on the pending (newly labelled) samples.
    fn previous_readout_mse(&mut self) -> f64 {
        let (states, targets) = self.window.pending_rows();
        if targets.is_empty() {
            return f64::NAN;
        }
        let units = self.reservoir.units();
        self.rows.resize(units, 0.0);
        let mut sum = 0.0;
        for (row, &y) in states.chunks_exact(units).zip(targets) {
            for (dst, &src) in self.rows.iter_mut().zip(row) {
                *dst = f64::from(src);
            }
            let err = self.readout.score(0, &self.rows) - y;
            sum += err * err;
        }
        sum / targets.len() as f64
    }

    /// Runs `decisions` decisions (continuing the episode in progress, if any), or until
    /// an observer returns `Break`.
    ///
    /// # Errors
    ///
    /// As [`step`](Self::step); the run stops at the first error.
    ///
    /// ```
    /// # let (mut agent, mut env) = resq::fitted_q::doc_agent();
    /// let s = agent.run(&mut env, 250, &mut ()).unwrap();
    /// assert_eq!(s.decisions, 250);
    /// assert_eq!(s.greedy + s.exploratory + s.forced, 250);
    /// ```
    pub fn run<E: Environment + ?Sized, O: Observer + ?Sized>(
        &mut self,
        env: &mut E,
        decisions: u64,
        observer: &mut O,
    ) -> Result<RunSummary> {
        self.run_while(env, observer, |summary, _| summary.decisions < decisions)
    }

    /// Runs until the current (or next) episode ends, or an observer returns `Break`.
    ///
    /// # Errors
    ///
    /// As [`step`](Self::step).
    ///
    /// ```
    /// # let (mut agent, mut env) = resq::fitted_q::doc_agent();
    /// let s = agent.run_episode(&mut env, &mut ()).unwrap();
    /// assert_eq!(s.episodes, 1);
    /// ```
    pub fn run_episode<E: Environment + ?Sized, O: Observer + ?Sized>(
        &mut self,
        env: &mut E,
        observer: &mut O,
    ) -> Result<RunSummary> {
        self.run_while(env, observer, |summary, _| summary.episodes == 0)
    }

    fn run_while<E: Environment + ?Sized, O: Observer + ?Sized>(
        &mut self,
        env: &mut E,
        observer: &mut O,
        go_on: impl Fn(&RunSummary, &Self) -> bool,
    ) -> Result<RunSummary> {
        let started = Instant::now();
        let mut summary = RunSummary::default();
        let refits_before = self.refits;
        while go_on(&summary, self) {
            let refit_started = self.refits;
            let t = Instant::now();
            let (report, flow) = self.step(env, observer)?;
            if self.refits != refit_started {
                summary.timings.refit += t.elapsed();
            }
            summary.decisions += 1;
            match report.kind {
                DecisionKind::Greedy => summary.greedy += 1,
                DecisionKind::Exploratory => summary.exploratory += 1,
                DecisionKind::Forced => summary.forced += 1,
            }
            if report.status.is_done() {
                summary.episodes += 1;
                summary.successes += u64::from(report.status.is_success());
            }
            if flow.is_break() {
                summary.stop = StopReason::Observer;
                break;
            }
        }
        summary.refits = self.refits - refits_before;
        summary.window_samples = self.window.len();
        summary.timings.total = started.elapsed();
        Ok(summary)
    }
}

fn merge(a: ControlFlow<()>, b: ControlFlow<()>) -> ControlFlow<()> {
    if a.is_break() || b.is_break() {
        ControlFlow::Break(())
    } else {
        ControlFlow::Continue(())
    }
}

/// A small trained agent and its environment, for the examples in these docs.
#[doc(hidden)]
pub fn doc_agent() -> (FittedQ, DocCorridor) {
    let env = DocCorridor { position: 0 };
    let config = FittedQConfig {
        reservoir: ReservoirConfig {
            units: 30,
            inputs: 3,
            ..ReservoirConfig::paper()
        },
        epsilon: EpsilonSchedule::constant(0.3).expect("valid"),
        retrain_every: 100,
        window: 1_000,
        horizon: 10,
        ..FittedQConfig::paper()
    };
    let mut agent = FittedQ::new(config, &env).expect("valid doc agent");
    let mut env2 = env.clone();
    agent.run(&mut env2, 300, &mut ()).expect("doc agent runs");
    (agent, env2)
}

/// A five-cell corridor for the doc examples: action 1 moves right (goal at the end),
/// action 0 stays; 20 decisions truncate.
#[doc(hidden)]
#[derive(Debug, Clone)]
pub struct DocCorridor {
    position: usize,
}

impl Environment for DocCorridor {
    type Error = std::convert::Infallible;
    fn observation_dim(&self) -> usize {
        2
    }
    fn num_actions(&self) -> usize {
        3
    }
    fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), Self::Error> {
        self.position = 0;
        obs.copy_from_slice(&[0.0, 1.0]);
        Ok(())
    }
    fn step(
        &mut self,
        action: usize,
        _rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> Result<crate::Step, Self::Error> {
        if action == 2 {
            self.position += 1;
        }
        obs.copy_from_slice(&[self.position as f64 / 5.0, 1.0]);
        let status = if self.position >= 5 {
            Status::Terminated { success: true }
        } else {
            Status::Running
        };
        Ok(crate::Step {
            reward: if status.is_success() { 0.0 } else { -1.0 },
            status,
        })
    }
}
