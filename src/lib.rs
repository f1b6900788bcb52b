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
//! ## The paper's learning loop
//!
//! [`FittedQ`] runs approximate policy iteration on any [`Environment`]: ε-greedy
//! decisions scored through the reservoir, h-step return targets at every episode's end,
//! and a sliding-window refit every `retrain_every` decisions (DESIGN.md §3). The e-puck
//! task of the paper is the `tmaze_epuck` example.
//!
//! ```
//! use resq::{EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig};
//! # let (_, mut env) = resq::fitted_q::doc_agent(); // a 5-cell corridor, 2 observations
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
#![cfg_attr(docsrs, feature(doc_cfg))]

mod env;
mod error;
pub mod fitted_q;
pub mod init;
pub mod memory_capacity;
pub mod metrics;
pub mod readout;
pub mod reservoir;
mod simd;
pub mod spectral;

pub use env::{ActionMask, Environment, Status, Step};
pub use error::{Error, Result};
pub use fitted_q::*;
pub use init::WeightDistribution;
pub use readout::{BatchSums, FitDiagnostics, NormalEquations, Readout, Ridge, Solver, SolverUsed};
pub use reservoir::{
    Activation, Candidates, Reservoir, ReservoirConfig, State, Topology, WeightStorage,
};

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
