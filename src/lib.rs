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
#![deny(missing_docs)]
#![cfg_attr(docsrs, feature(doc_cfg))]

mod env;
mod error;
pub mod fitted_q;
pub mod init;
pub mod metrics;
pub mod readout;
pub mod reservoir;
pub mod spectral;

pub use env::{ActionMask, Environment, Status, Step};
pub use error::{Error, Result};
pub use fitted_q::*;
pub use init::WeightDistribution;
pub use readout::{BatchSums, FitDiagnostics, NormalEquations, Readout, Ridge, Solver, SolverUsed};
pub use reservoir::{Activation, Candidates, Reservoir, ReservoirConfig, State, WeightStorage};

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
