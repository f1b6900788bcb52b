//! Environments shared by the integration tests, implemented outside the crate.
#![allow(dead_code)]

use std::convert::Infallible;

use rand::{Rng, RngExt};
use resq::{ActionMask, Environment, Status, Step};

/// A Bakker-style cued T-maze: a corridor of `length` cells ending at a junction. The
/// cue (±1) is visible only in the first observation; at the junction the agent must
/// turn to the cued side: action 0 = left (cue +1), 2 = right (cue −1), 1 = forward.
///
/// Observation: `[cue signal, in corridor, at junction]`. Reward −1 per decision, 0 for
/// the correct turn (success); the wrong turn ends the episode as a failure; bumping
/// (turning in the corridor, forward at the junction) wastes a decision.
#[derive(Debug, Clone)]
pub struct CuedTMaze {
    pub length: usize,
    pub max_decisions: usize,
    /// Cue to use at the next reset instead of a random one.
    pub forced_cue: Option<i8>,
    position: usize,
    cue: i8,
    decisions: usize,
}

impl CuedTMaze {
    pub fn new(length: usize) -> Self {
        CuedTMaze {
            length,
            max_decisions: 3 * length + 3,
            forced_cue: None,
            position: 0,
            cue: 1,
            decisions: 0,
        }
    }

    pub fn cue(&self) -> i8 {
        self.cue
    }

    fn observe(&self, obs: &mut [f64], show_cue: bool) {
        obs[0] = if show_cue { f64::from(self.cue) } else { 0.0 };
        obs[1] = f64::from(u8::from(self.position < self.length));
        obs[2] = f64::from(u8::from(self.position == self.length));
    }
}

impl Environment for CuedTMaze {
    type Error = Infallible;

    fn observation_dim(&self) -> usize {
        3
    }

    fn num_actions(&self) -> usize {
        3
    }

    fn reset(&mut self, rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), Infallible> {
        self.cue = self
            .forced_cue
            .unwrap_or(if rng.random_bool(0.5) { 1 } else { -1 });
        self.position = 0;
        self.decisions = 0;
        self.observe(obs, true);
        Ok(())
    }

    fn step(
        &mut self,
        action: usize,
        _rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> Result<Step, Infallible> {
        self.decisions += 1;
        let mut status = Status::Running;
        if self.position < self.length {
            if action == 1 {
                self.position += 1;
            }
        } else if action != 1 {
            let turned_left = action == 0;
            status = Status::Terminated {
                success: turned_left == (self.cue == 1),
            };
        }
        if status == Status::Running && self.decisions >= self.max_decisions {
            status = Status::Truncated;
        }
        self.observe(obs, false);
        let reward = if status.is_success() { 0.0 } else { -1.0 };
        Ok(Step { reward, status })
    }
}

/// Episodes of exactly `length` decisions; `forced` restricts every decision to action 0.
#[derive(Debug, Clone)]
pub struct FixedLength {
    pub length: usize,
    pub forced: bool,
    /// Fail with an error at this global step count, once.
    pub fail_at: Option<usize>,
    /// Report a NaN observation after this global step count, once.
    pub nan_at: Option<usize>,
    /// The cost of a step that does not succeed (reward −cost).
    pub step_cost: f64,
    pub steps: usize,
    t: usize,
}

impl FixedLength {
    pub fn new(length: usize) -> Self {
        FixedLength {
            length,
            forced: false,
            fail_at: None,
            nan_at: None,
            step_cost: 1.0,
            steps: 0,
            t: 0,
        }
    }
}

#[derive(Debug)]
pub struct SensorFault(pub usize);

impl std::fmt::Display for SensorFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "sensor fault at step {}", self.0)
    }
}

impl std::error::Error for SensorFault {}

impl Environment for FixedLength {
    type Error = SensorFault;

    fn observation_dim(&self) -> usize {
        2
    }

    fn num_actions(&self) -> usize {
        3
    }

    fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) -> Result<(), SensorFault> {
        self.t = 0;
        obs.copy_from_slice(&[0.0, 1.0]);
        Ok(())
    }

    fn step(
        &mut self,
        action: usize,
        rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> Result<Step, SensorFault> {
        if self.fail_at == Some(self.steps) {
            self.fail_at = None;
            return Err(SensorFault(self.steps));
        }
        self.steps += 1;
        self.t += 1;
        obs[0] = self.t as f64 / self.length as f64 + 0.01 * rng.random::<f64>();
        obs[1] = action as f64;
        if self.nan_at == Some(self.steps) {
            self.nan_at = None;
            obs[0] = f64::NAN;
        }
        let status = if self.t >= self.length {
            Status::Terminated {
                success: action == 2,
            }
        } else {
            Status::Running
        };
        Ok(Step {
            reward: if status.is_success() {
                0.0
            } else {
                -self.step_cost
            },
            status,
        })
    }

    fn allowed_actions(&self) -> ActionMask {
        if self.forced {
            ActionMask::only(0)
        } else {
            ActionMask::all(3)
        }
    }
}
