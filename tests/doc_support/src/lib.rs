//! A small environment and a trained agent that resq's documentation examples share.
//!
//! A dev-dependency of resq only (not published): the examples in the API docs need a
//! trained agent, and this keeps such helpers out of the crate users get.

use rand::Rng;

use resq::{Environment, EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig, Status, Step};

/// A small trained agent and its environment, for the examples in these docs.
pub fn doc_agent() -> (FittedQ, DocCorridor) {
    let env = DocCorridor::default();
    let config = FittedQConfig {
        reservoir: ReservoirConfig {
            units: 30,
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
#[derive(Debug, Clone, Default)]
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
    fn reset(&mut self, _rng: &mut dyn Rng, obs: &mut [f64]) -> std::result::Result<(), Self::Error> {
        self.position = 0;
        obs.copy_from_slice(&[0.0, 1.0]);
        Ok(())
    }
    fn step(
        &mut self,
        action: usize,
        _rng: &mut dyn Rng,
        obs: &mut [f64],
    ) -> std::result::Result<Step, Self::Error> {
        if action == 2 {
            self.position += 1;
        }
        obs.copy_from_slice(&[self.position as f64 / 5.0, 1.0]);
        let status = if self.position >= 5 {
            Status::Terminated { success: true }
        } else {
            Status::Running
        };
        Ok(Step {
            reward: if status.is_success() { 0.0 } else { -1.0 },
            status,
        })
    }
}
