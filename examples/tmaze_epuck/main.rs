//! The e-puck T-maze of Antonelo & Schrauwen (DESIGN.md §4), simulation half: this
//! placeholder drives the scripted controller for both cues and prints the outcomes.

mod arena;
mod bfs;
mod epuck;
mod task;

use resq::Environment;

use crate::arena::Side;
use crate::task::{OBSERVATION_DIM, TMaze, TaskConfig, scripted_actions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut env = TMaze::new(TaskConfig::noise_free())?;
    let mut rng = resq::seeded_rng(0);
    let mut obs = [0.0; OBSERVATION_DIM];
    for cue in [Side::Left, Side::Right] {
        env.set_next_cue(Some(cue));
        env.reset(&mut rng, &mut obs)?;
        for a in scripted_actions(cue) {
            if env.step(a.index(), &mut rng, &mut obs)?.status.is_done() {
                break;
            }
        }
        println!("{cue:?}: {:?}", env.summary());
    }
    Ok(())
}
