//! # resq — reservoir computing for reinforcement learning
//!
//! resq reproduces and generalizes Antonelo & Schrauwen, *Learning navigation attractors
//! for mobile robots with reinforcement learning and reservoir computing*: a fixed random
//! recurrent network (an echo state network, the [`Reservoir`]) turns a partially
//! observable input stream into a rich state, and only a linear [`Readout`] is trained,
//! by least squares on streaming normal equations ([`NormalEquations`], [`Ridge`]).
//! Used as the Q-function of an ε-greedy agent and retrained in batch from the agent's own
//! experience ([`FittedQ`]), it solves tasks that need memory, behind the
//! [`Environment`] trait.
//!
//! ## A reservoir and a readout
//!
//! Drive a reservoir with a signal and fit a readout that recalls the input of three steps
//! ago — something only a network with memory can do:
//!
//! ```
//! use resq::{NormalEquations, ReservoirConfig, Ridge};
//!
//! let mut rng = resq::seeded_rng(7);
//! let reservoir = ReservoirConfig { units: 100, inputs: 1, leak_rate: 1.0, ..ReservoirConfig::paper() }
//!     .build(&mut rng)?;
//! let signal: Vec<f64> = (0..2_000).map(|t| ((t * 7919) % 101) as f64 / 50.0 - 1.0).collect();
//! let states = reservoir.run(&signal)?; // 2 000 × 100, row-major
//!
//! let mut normal_equations = NormalEquations::new(100, 1)?;
//! for t in 100..2_000 {
//!     normal_equations.add(&states[t * 100..(t + 1) * 100], &[signal[t - 3]])?;
//! }
//! let readout = normal_equations.solve(&Ridge::default())?;
//! let recalled = readout.predict_scalar(&states[1_999 * 100..])?;
//! assert!((recalled - signal[1_996]).abs() < 0.2);
//! # Ok::<(), resq::Error>(())
//! ```
//!
//! ## Time series
//!
//! [`Esn`] is the pipeline every reservoir-computing user starts with: drive the
//! reservoir with one or many sequences (reset and washout at each), fit the readout on
//! the features `[x(t); u(t)]` and an intercept, then [`predict`](Esn::predict) open loop
//! or [`generate`](Esn::generate) closed loop after a [`warm_up`](Esn::warm_up). Output
//! feedback (teacher-forced in training) and seeded state noise are options of
//! [`EsnConfig`]. [`datasets`] generates the usual benchmarks (Mackey–Glass, NARMA,
//! Lorenz, Rössler, Hénon, logistic) and [`metrics`] scores forecasts (NRMSE with a
//! chosen normalization, NRMSE at a horizon, valid prediction time). For a stream that
//! arrives in chunks, [`warm_up_from`](Esn::warm_up_from) continues from a state and
//! [`harvest`](Esn::harvest) returns the readout's features, so any
//! [`Trainer`](readout::Trainer) (RLS, LMS, ridge) can learn chunk by chunk and
//! [`set_readout`](Esn::set_readout) installs the result. The
//! `mackey_glass` and `forecast` examples run the standard experiments.
//!
//! ```
//! use resq::{EsnConfig, ReservoirConfig, Sequence, datasets, metrics};
//! // NARMA-10 one step ahead, trained on two episodes of different lengths.
//! let task = datasets::narma(10, 3_000, &mut resq::seeded_rng(0))?;
//! let config = EsnConfig {
//!     reservoir: ReservoirConfig { units: 200, inputs: 1, ..EsnConfig::default().reservoir },
//!     ..EsnConfig::default()
//! };
//! let mut esn = config.build(&mut resq::seeded_rng(1))?;
//! esn.fit(&[
//!     Sequence::new(&task.inputs[..1_200], &task.targets[..1_200]),
//!     Sequence::new(&task.inputs[1_200..2_500], &task.targets[1_200..2_500]),
//! ])?;
//! let mut state = esn.warm_up(&task.inputs[2_400..2_500], None)?;
//! let predicted = esn.predict(&mut state, &task.inputs[2_500..])?;
//! assert!(metrics::nrmse(&predicted, &task.targets[2_500..])? < 0.6);
//! # Ok::<(), resq::Error>(())
//! ```
//!
//! ## The paper's learning loop
//!
//! [`FittedQ`] runs approximate policy iteration on any [`Environment`]: ε-greedy
//! decisions scored through the reservoir, h-step return targets at every episode's end,
//! and a sliding-window refit every `retrain_every` decisions ([`fitted_q`] lists the steps). The e-puck
//! task of the paper is the `tmaze_epuck` example.
//!
//! ```
//! use resq::{EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig};
//! # let (_, mut env) = resq_doc_support::doc_agent(); // a 5-cell corridor, 2 observations
//! let config = FittedQConfig {
//!     reservoir: ReservoirConfig { units: 50, inputs: 3, ..ReservoirConfig::paper() },
//!     epsilon: EpsilonSchedule::new(vec![0.5, 0.1], vec![2_000, 4_000])?,
//!     horizon: 10,
//!     retrain_every: 200,
//!     window: 2_000,
//!     ..FittedQConfig::paper()
//! };
//! let mut agent = FittedQ::new(config, &env)?;
//! agent.run(&mut env, 4_000, &mut ())?;
//! let eval = agent.policy().evaluate(&mut env, 20, &mut resq::seeded_rng(1))?;
//! assert!(eval.success_rate() > 0.9);
//! # Ok::<(), resq::Error>(())
//! ```
#![deny(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]
#![deny(clippy::undocumented_unsafe_blocks)]
#![cfg_attr(docsrs, feature(doc_cfg))]

#[cfg(feature = "serde")]
mod checksum;
pub mod datasets;
mod env;
mod error;
pub mod esn;
pub mod fitted_q;
pub mod init;
#[cfg(feature = "serde")]
pub mod io;
mod memory;
pub mod memory_capacity;
pub mod metrics;
pub mod readout;
pub mod reservoir;
mod scale;
mod simd;
pub mod spectral;

// The root holds what a user names in most programs; everything else (reports, sums,
// learners, diagnostics) is one module path away.
pub use env::{ActionMask, Environment, Status, Step};
pub use error::{Error, Result};
pub use esn::{Esn, EsnConfig, EsnState, Sequence};
pub use fitted_q::{
    AbsorbingReward, ActionEncoding, Critic, EpsilonSchedule, Evaluation, FittedQ, FittedQConfig,
    Observer, Policy, RewardExtension, TrainedAgent, WindowEviction,
};
pub use init::WeightDistribution;
pub use readout::{NormalEquations, Readout, Ridge, Solver};
pub use reservoir::{
    Activation, Candidates, ProductPrecision, Reservoir, ReservoirConfig, State, Topology,
    WeightStorage,
};
pub use spectral::SpectralMethod;

/// The hidden field that keeps a config struct open to new fields.
///
/// Configs ([`ReservoirConfig`], [`FittedQConfig`], [`EsnConfig`], [`Ridge`],
/// [`AbsorbingReward`]) have
/// public fields plus `non_exhaustive: NonExhaustive`, which code outside resq cannot
/// name a value for: it builds a config from a preset with struct-update syntax, so a
/// field added in a later version does not break it.
///
/// ```
/// let config = resq::ReservoirConfig { units: 50, ..resq::ReservoirConfig::paper() };
/// assert_eq!(config.non_exhaustive, resq::NonExhaustive::default());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct NonExhaustive(());

/// The random number generator resq seeds everywhere: ChaCha8, whose output is specified
/// and portable across platforms and versions, so "same seed, same result" holds.
///
/// ```
/// use rand::RngExt;
/// let a: u64 = resq::seeded_rng(42).random();
/// let b: u64 = resq::seeded_rng(42).random();
/// assert_eq!(a, b);
/// ```
pub type SeededRng = rand::rngs::ChaCha8Rng;

/// A [`SeededRng`] from a 64-bit seed.
///
/// ```
/// let mut rng = resq::seeded_rng(0);
/// let reservoir = resq::ReservoirConfig { units: 50, inputs: 2, ..resq::ReservoirConfig::paper() }
///     .build(&mut rng)
///     .unwrap();
/// assert_eq!(reservoir.units(), 50);
/// ```
pub fn seeded_rng(seed: u64) -> SeededRng {
    use rand::SeedableRng;
    SeededRng::seed_from_u64(seed)
}

/// The README's code blocks, compiled and run as doctests.
#[doc = include_str!("../README.md")]
#[cfg(doctest)]
pub struct ReadmeDoctests;
