//! The [`Environment`] trait: the interface between a task and an agent.
//!
//! An environment has a fixed observation dimension and a fixed number of discrete
//! actions. The agent owns the observation buffer and the random number generator: the
//! environment writes observations into the caller's buffer (no allocation per step) and
//! draws all its randomness from the `&mut dyn Rng` it is handed, so a single seed makes a
//! whole run reproducible.

use rand::Rng;

/// A task that an agent can act in.
///
/// The trait is object safe (`Box<dyn Environment<Error = E>>` works). Randomness is
/// passed in as `&mut dyn Rng` on every call that may need it; an environment keeps no
/// generator of its own, so that the agent's seed decides everything.
///
/// Simulations that cannot fail use [`std::convert::Infallible`] as their error type.
///
/// # Example
///
/// A one-step guessing game: the agent wins by choosing the action equal to the hidden
/// coin, which it sees in the observation.
///
/// ```
/// use std::convert::Infallible;
/// use rand::{Rng, RngExt};
/// use resq::{Environment, Status, Step};
///
/// struct Coin { side: usize }
///
/// impl Environment for Coin {
///     type Error = Infallible;
///     fn observation_dim(&self) -> usize { 1 }
///     fn num_actions(&self) -> usize { 2 }
///     fn reset(&mut self, rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), Infallible> {
///         self.side = rng.random_range(0..2);
///         obs[0] = self.side as f64;
///         Ok(())
///     }
///     fn step(&mut self, action: usize, _rng: &mut dyn Rng, obs: &mut [f64])
///         -> Result<Step, Infallible>
///     {
///         obs[0] = 0.0;
///         let success = action == self.side;
///         Ok(Step { reward: if success { 0.0 } else { -1.0 }, status: Status::Terminated { success } })
///     }
/// }
///
/// let mut env = Coin { side: 0 };
/// let mut rng = resq::seeded_rng(7);
/// let mut obs = [0.0];
/// env.reset(&mut rng, &mut obs).unwrap();
/// let step = env.step(obs[0] as usize, &mut rng, &mut obs).unwrap();
/// assert_eq!(step.status, Status::Terminated { success: true });
/// ```
pub trait Environment {
    /// The error an environment can fail with (`Infallible` for simulations).
    type Error: std::error::Error + Send + Sync + 'static;

    /// Length of the observation vector written by [`reset`](Self::reset) and
    /// [`step`](Self::step). Constant for the environment's lifetime.
    fn observation_dim(&self) -> usize;

    /// Number of discrete actions, numbered `0..num_actions()`. At most
    /// [`ActionMask::MAX_ACTIONS`]. Constant for the environment's lifetime.
    fn num_actions(&self) -> usize;

    /// Starts a new episode and writes its first observation into `observation`
    /// (length [`observation_dim`](Self::observation_dim)).
    ///
    /// # Errors
    ///
    /// Whatever the environment reports; the agent abandons the episode.
    fn reset(&mut self, rng: &mut dyn Rng, observation: &mut [f64]) -> Result<(), Self::Error>;

    /// Executes `action` (one of the currently [allowed](Self::allowed_actions) ones), writes
    /// the next observation into `observation` and returns the reward and whether the
    /// episode goes on.
    ///
    /// # Errors
    ///
    /// Whatever the environment reports; the agent abandons the episode.
    fn step(
        &mut self,
        action: usize,
        rng: &mut dyn Rng,
        observation: &mut [f64],
    ) -> Result<Step, Self::Error>;

    /// The actions allowed in the current state. Default: all of them.
    ///
    /// A state in which exactly one action is allowed is a *forced* step: the agent
    /// executes it and drives its reservoir, but does not learn from it.
    fn allowed_actions(&self) -> ActionMask {
        ActionMask::all(self.num_actions())
    }
}

/// The result of one [`Environment::step`].
///
/// ```
/// let s = resq::Step { reward: -1.0, status: resq::Status::Running };
/// assert!(!s.status.is_done());
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// Reward for the action just taken.
    pub reward: f64,
    /// Whether the episode goes on.
    pub status: Status,
}

/// Whether an episode goes on after a step.
///
/// *Terminated* means the task itself ended (goal reached, crash); *truncated* means it
/// was cut off from outside (a time limit) and could have gone on. Learning treats the two
/// differently (see [`AbsorbingReward`](crate::AbsorbingReward)).
///
/// ```
/// use resq::Status;
/// assert!(Status::Truncated.is_done());
/// assert!(Status::Terminated { success: true }.is_success());
/// assert!(!Status::Truncated.is_success());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Status {
    /// The episode goes on.
    Running,
    /// The episode ended by the task's own rules.
    Terminated {
        /// Whether it ended in success (goal) or failure (crash).
        success: bool,
    },
    /// The episode was cut off (time limit).
    Truncated,
}

impl Status {
    /// `true` unless [`Status::Running`].
    ///
    /// ```
    /// assert!(!resq::Status::Running.is_done());
    /// ```
    pub fn is_done(self) -> bool {
        !matches!(self, Status::Running)
    }

    /// `true` only for `Terminated { success: true }`.
    ///
    /// ```
    /// assert!(!resq::Status::Terminated { success: false }.is_success());
    /// ```
    pub fn is_success(self) -> bool {
        matches!(self, Status::Terminated { success: true })
    }
}

/// A set of allowed actions, at most [`ActionMask::MAX_ACTIONS`] of them.
///
/// ```
/// use resq::ActionMask;
/// let mask = ActionMask::only(1);
/// assert_eq!(mask.count(), 1);
/// assert!(mask.contains(1) && !mask.contains(0));
/// assert_eq!(ActionMask::all(3).iter().collect::<Vec<_>>(), vec![0, 1, 2]);
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct ActionMask(u64);

impl ActionMask {
    /// The largest number of actions a mask can hold.
    pub const MAX_ACTIONS: usize = 64;

    /// All of actions `0..n`.
    ///
    /// # Panics
    ///
    /// If `n > MAX_ACTIONS`.
    ///
    /// ```
    /// assert_eq!(resq::ActionMask::all(4).count(), 4);
    /// ```
    pub fn all(n: usize) -> Self {
        assert!(n <= Self::MAX_ACTIONS, "at most 64 actions, got {n}");
        if n == Self::MAX_ACTIONS {
            ActionMask(u64::MAX)
        } else {
            ActionMask((1u64 << n) - 1)
        }
    }

    /// The empty set.
    ///
    /// ```
    /// assert!(resq::ActionMask::none().is_empty());
    /// ```
    pub fn none() -> Self {
        ActionMask(0)
    }

    /// Just `action`.
    ///
    /// # Panics
    ///
    /// If `action >= MAX_ACTIONS`.
    ///
    /// ```
    /// assert!(resq::ActionMask::only(2).contains(2));
    /// ```
    pub fn only(action: usize) -> Self {
        Self::none().with(action)
    }

    /// This set plus `action`.
    ///
    /// # Panics
    ///
    /// If `action >= MAX_ACTIONS`.
    ///
    /// ```
    /// let m = resq::ActionMask::none().with(0).with(2);
    /// assert_eq!(m.iter().collect::<Vec<_>>(), vec![0, 2]);
    /// ```
    pub fn with(self, action: usize) -> Self {
        assert!(action < Self::MAX_ACTIONS, "action {action} >= 64");
        ActionMask(self.0 | (1 << action))
    }

    /// Whether `action` is in the set.
    ///
    /// ```
    /// assert!(!resq::ActionMask::all(2).contains(2));
    /// ```
    pub fn contains(self, action: usize) -> bool {
        action < Self::MAX_ACTIONS && self.0 & (1 << action) != 0
    }

    /// Number of actions in the set.
    ///
    /// ```
    /// assert_eq!(resq::ActionMask::all(3).count(), 3);
    /// ```
    pub fn count(self) -> usize {
        self.0.count_ones() as usize
    }

    /// Whether the set is empty.
    ///
    /// ```
    /// assert!(!resq::ActionMask::all(1).is_empty());
    /// ```
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The actions in increasing order.
    ///
    /// ```
    /// assert_eq!(resq::ActionMask::only(5).iter().next(), Some(5));
    /// ```
    pub fn iter(self) -> impl Iterator<Item = usize> {
        let mut bits = self.0;
        std::iter::from_fn(move || {
            if bits == 0 {
                None
            } else {
                let a = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                Some(a)
            }
        })
    }

    /// The `i`-th allowed action in increasing order, if any.
    ///
    /// ```
    /// assert_eq!(resq::ActionMask::none().with(1).with(3).nth(1), Some(3));
    /// ```
    pub fn nth(self, i: usize) -> Option<usize> {
        self.iter().nth(i)
    }
}
