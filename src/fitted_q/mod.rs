//! Fitted-Q / approximate policy iteration with a reservoir critic (paper Fig. 1, §2.1).
//!
//! An ε-greedy agent whose Q(s̃, a) is a [`Reservoir`] fed `[observation, action
//! encoding]` followed by a linear [`Readout`], retrained in batch from its own experience.
//! Per decision (the loop is described in `docs/ARCHITECTURE.md`):
//!
//! 1. read the observation; 2. score every allowed action with one recurrent product
//!    ([`Reservoir::candidates`]); 3. with probability ε take a uniformly random allowed
//!    action instead; 4. commit the reservoir state of the executed action; 5. step the
//!    environment; 6. keep (state, reward) as a sample if the decision was greedy (not
//!    forced, not exploratory); 7. at episode end label the samples with h-step returns;
//!    8. every `retrain_every` decisions refit the readout on the samples of the last
//!    `window` decisions, through a sliding-window [`NormalEquations`] accumulator (cost
//!    O(new · n²) per refit, not O(window · n²)) — or, with an online [`Critic`] (RLS,
//!    LMS), absorb the newly labelled samples into it and forget by its own rule.

mod config;
mod critic;
mod observe;
mod policy;
mod samples;
mod schedule;

use std::ops::ControlFlow;
use std::time::Instant;

use rand::SeedableRng;

pub use config::{ActionEncoding, FittedQConfig, MAX_WINDOW_BATCHES};
pub use critic::Critic;
pub use observe::{
    DecisionKind, DecisionReport, EpisodeReport, EpsilonChange, Observer, RefitReport, RunSummary,
    StopReason, Timings,
};
pub use policy::{Evaluation, Policy, TrainedAgent};
pub use samples::{AbsorbingReward, RewardExtension, WindowEviction, h_step_returns};
pub use schedule::EpsilonSchedule;

use critic::OnlineCritic;
use policy::{Scratch, check_env_fits, env_error};
use samples::{EpisodeBuffer, SampleWindow};

use crate::{Environment, NormalEquations, Readout, Reservoir, Result, SeededRng, State, Status};

/// The learning agent. See the [module docs](self) for the loop it runs.
///
/// ```
/// use resq::{FittedQ, FittedQConfig, ReservoirConfig, EpsilonSchedule};
/// # let (_, mut env) = resq_doc_support::doc_agent();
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
    /// The RLS / LMS learner when the critic is online (then the window only buffers
    /// samples until the next refit).
    online: Option<OnlineCritic>,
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
    /// A fresh agent for `env`: builds the reservoir from `config.seed` (units relabelled
    /// so that those the action inputs do not reach come first, see
    /// [`reservoir`](Self::reservoir)); the readout starts at zero (every action scores
    /// 0, so the first greedy choices are uniform).
    ///
    /// The reservoir's input count is derived, not asked for: it is set to
    /// `env.observation_dim()` + the action encoding's width, whatever
    /// `config.reservoir.inputs` says ([`config`](Self::config) reports the derived value).
    ///
    /// # Errors
    ///
    /// Validation errors of `config`; [`Error::TooLarge`](crate::Error::TooLarge) if the
    /// reservoir and the accumulator's 16(n+1)² bytes cannot be allocated (asked for up
    /// front, before anything is built);
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) if the encoding's
    /// number of actions differs from the environment's;
    /// [`Error::InvalidParameter`](crate::Error::InvalidParameter) (`inputs`) if the
    /// observation dimension plus the action width overflows.
    ///
    /// ```
    /// # let (_, env) = resq_doc_support::doc_agent(); // 2 observations, 1 action input
    /// let config = resq::FittedQConfig {
    ///     reservoir: resq::ReservoirConfig { units: 20, ..resq::ReservoirConfig::paper() },
    ///     ..resq::FittedQConfig::paper()
    /// };
    /// let agent = resq::FittedQ::new(config, &env)?;
    /// assert_eq!(agent.reservoir().inputs(), 3);
    /// assert_eq!(agent.config().reservoir.inputs, 3);
    /// # Ok::<(), resq::Error>(())
    /// ```
    pub fn new<E: Environment + ?Sized>(mut config: FittedQConfig, env: &E) -> Result<Self> {
        config.reservoir.inputs = env
            .observation_dim()
            .checked_add(config.actions.width())
            .ok_or_else(|| crate::Error::InvalidParameter {
                name: "inputs",
                value: format!(
                    "{} observations + {} action inputs",
                    env.observation_dim(),
                    config.actions.width()
                ),
                expected: "a sum that fits in usize",
            })?;
        config.validate()?;
        // The reservoir and the accumulator (16 bytes per sum of the (n+1)² Gram matrix),
        // asked for together before either is built.
        let m = config.reservoir.units as u128 + 1;
        let accumulator = crate::memory::bytes_of::<[f64; 2]>(m.saturating_mul(m + 1));
        crate::memory::check_obtainable(
            "FittedQ reservoir and accumulator",
            config
                .reservoir
                .estimated_bytes()
                .saturating_add(accumulator),
        )?;
        let reservoir = config
            .reservoir
            .build(&mut stream(config.seed, RESERVOIR_STREAM))?;
        check_env_fits(&reservoir, &config.actions, env)?;
        // The units the action inputs do not reach first: every candidate of a decision
        // shares their next state, so it is computed once.
        let scratch = Scratch::new(env.observation_dim(), &config.actions);
        let reservoir = reservoir.with_unreached_units_first(scratch.action_inputs())?;
        let units = reservoir.units();
        Ok(FittedQ {
            readout: Readout::zeros(units, 1),
            accumulator: NormalEquations::new(units, 1)?.with_threads(config.refit_threads)?,
            online: OnlineCritic::new(&config.critic, units)?,
            window: SampleWindow::new(units, config.eviction, config.window, config.retrain_every),
            episode: EpisodeBuffer::default(),
            state: reservoir.zero_state(),
            scratch,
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
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.config().reservoir.units, agent.reservoir().units());
    /// ```
    pub fn config(&self) -> &FittedQConfig {
        &self.config
    }

    /// The critic's reservoir: the one `config.reservoir` builds from the seed, with its
    /// units relabelled by [`Reservoir::with_unreached_units_first`] for the action inputs
    /// (an equivalent network whose decisions compute fewer units).
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.reservoir().inputs(), 3);
    /// ```
    pub fn reservoir(&self) -> &Reservoir {
        &self.reservoir
    }

    /// The current readout (zero before the first refit).
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.readout().n_outputs(), 1);
    /// ```
    pub fn readout(&self) -> &Readout {
        &self.readout
    }

    /// The reservoir state after the last decision (zero at an episode's start).
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.state().len(), agent.reservoir().units());
    /// ```
    pub fn state(&self) -> &State {
        &self.state
    }

    /// Decisions made so far (the ε schedule's clock).
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.decisions(), 300);
    /// ```
    pub fn decisions(&self) -> u64 {
        self.decisions
    }

    /// Episodes finished so far.
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert!(agent.episodes() > 0);
    /// ```
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// ε for the next decision.
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert_eq!(agent.epsilon(), 0.3);
    /// ```
    pub fn epsilon(&self) -> f64 {
        self.config.epsilon.epsilon(self.decisions)
    }

    /// Memory the window keeps in sums so that samples can leave it in O(n²): the
    /// eviction bins of [`WindowEviction::Sample`] or the batches of
    /// [`WindowEviction::Batch`] (0 with [`WindowEviction::SampleLowMemory`], or when the
    /// bins would not fit; see [`WindowEviction::Sample`]). In bytes.
    ///
    /// ```
    /// # let (mut agent, mut env) = resq_doc_support::doc_agent();
    /// agent.run(&mut env, 1_000, &mut ()).unwrap();
    /// // The doc agent: 30 units, a refit every 100 decisions, a window of 1 000.
    /// let per_bin = 8 * (agent.reservoir().units() + 1) * (agent.reservoir().units() + 2);
    /// assert_eq!(agent.kept_sums_bytes(), 10 * per_bin); // one bin per 100 decisions
    /// ```
    pub fn kept_sums_bytes(&self) -> usize {
        self.window.kept_sums_bytes()
    }

    /// Labelled samples currently in the window (with an online [`Critic`], those
    /// waiting for the next refit: the learner keeps no window).
    ///
    /// ```
    /// # let (agent, _) = resq_doc_support::doc_agent();
    /// assert!(agent.window_samples() > 0);
    /// ```
    pub fn window_samples(&self) -> usize {
        self.window.len()
    }

    /// The greedy policy of the current readout.
    ///
    /// ```
    /// # let (agent, mut env) = resq_doc_support::doc_agent();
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
    /// # let (agent, _) = resq_doc_support::doc_agent();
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
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) before anything
    /// changes if `env`'s observation dimension or action count is not the agent's.
    /// Environment errors and non-finite observations or rewards: the decision did not
    /// happen, the episode in progress is abandoned and its samples dropped; the next call
    /// starts a new one. Solver errors of a refit due after this decision: the decision
    /// did happen (it is counted and the episode goes on), the window was updated, and the
    /// previous readout stays in force.
    ///
    /// ```
    /// # let (mut agent, mut env) = resq_doc_support::doc_agent();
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
        // An environment other than the agent's shape would write past the observation
        // buffer (or act out of range): refused before anything changes.
        check_env_fits(&self.reservoir, &self.config.actions, env)?;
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
            flow = merge(flow, self.finish_episode(step.status, observer)?);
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

    /// Labels the episode's samples and ends it; on an overflowing return the episode is
    /// abandoned (its samples dropped) and the error returned.
    fn finish_episode<O: Observer + ?Sized>(
        &mut self,
        status: Status,
        observer: &mut O,
    ) -> Result<ControlFlow<()>> {
        let report = EpisodeReport {
            episode: self.episodes,
            start_decision: self.episode_start,
            length: self.episode.len(),
            total_reward: self.episode_reward,
            status,
            samples: self.episode.samples(),
        };
        self.episodes += 1;
        self.episode_active = false;
        self.episode.finish_into(
            &mut self.window,
            self.config.absorbing.for_status(status),
            self.config.horizon,
            self.config.discount,
        )?;
        Ok(observer.episode_ended(&report))
    }

    /// Refits the readout on the window's samples now (it also happens automatically
    /// every `retrain_every` decisions). Does nothing if the window holds no samples.
    ///
    /// # Errors
    ///
    /// Solver errors (e.g. [`Error::Singular`](crate::Error::Singular) with a Cholesky-only ridge and too few
    /// samples); the previous readout then stays in force. With an online
    /// [`Critic`], the learner's errors (e.g.
    /// [`Error::NotPositiveDefinite`](crate::Error::NotPositiveDefinite) from RLS): the
    /// samples absorbed before the failure stay absorbed, the rest of this refit's are
    /// dropped, and the previous readout stays in force.
    ///
    /// ```
    /// # let (mut agent, _) = resq_doc_support::doc_agent();
    /// let flow = agent.refit(&mut ()).unwrap();
    /// assert!(flow.is_continue());
    /// ```
    pub fn refit<O: Observer + ?Sized>(&mut self, observer: &mut O) -> Result<ControlFlow<()>> {
        let started = Instant::now();
        let added = self.window.pending();
        let new_sample_mse = self.previous_readout_mse();
        if self.online.is_some() {
            return self.refit_online(observer, started, added, new_sample_mse);
        }
        let before = self.window.len();
        self.window
            .sync(&mut self.accumulator, self.decisions, self.config.window)?;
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

    /// [`refit`](Self::refit) for an online critic: the pending samples are absorbed one
    /// by one and dropped; the readout becomes the learner's current one.
    fn refit_online<O: Observer + ?Sized>(
        &mut self,
        observer: &mut O,
        started: Instant,
        added: usize,
        new_sample_mse: f64,
    ) -> Result<ControlFlow<()>> {
        let Some(online) = self.online.as_mut() else {
            return Ok(ControlFlow::Continue(()));
        };
        let row = &mut self.rows;
        row.resize(self.reservoir.units(), 0.0);
        let trainer = online.trainer();
        let absorbed = self.window.drain_pending(|state, target| {
            for (dst, &src) in row.iter_mut().zip(state) {
                *dst = f64::from(src);
            }
            trainer.train(row, &[target])
        });
        self.refits += 1;
        let readout = online.readout();
        absorbed?;
        if online.samples() == 0 {
            return Ok(ControlFlow::Continue(()));
        }
        self.readout = readout?;
        Ok(observer.refit_done(&RefitReport {
            decision: self.decisions,
            samples: online.samples() as usize,
            added,
            removed: 0,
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
    /// # let (mut agent, mut env) = resq_doc_support::doc_agent();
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
    /// # let (mut agent, mut env) = resq_doc_support::doc_agent();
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
