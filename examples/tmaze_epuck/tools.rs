//! Checks of the simulation itself, behind command-line flags: a scripted controller,
//! the breadth-first solvability search, and the cost of one environment decision.

use std::time::Instant;

use rand::RngExt;
use resq::Environment;

use crate::arena::Side;
use crate::bfs;
use crate::task::{OBSERVATION_DIM, TMaze, TaskConfig, TrajectoryRecording, scripted_actions};

type ToolResult = Result<(), Box<dyn std::error::Error>>;

/// Runs the scripted controller once per cue, noise off and on, and prints the outcomes.
pub fn scripted() -> ToolResult {
    for (name, config) in [
        ("noise off", TaskConfig::noise_free()),
        ("noise on", TaskConfig::default()),
    ] {
        let mut env = TMaze::new(config)?;
        let mut rng = resq::seeded_rng(0);
        let mut obs = [0.0; OBSERVATION_DIM];
        for cue in [Side::Left, Side::Right] {
            env.set_next_cue(Some(cue.route()));
            env.reset(&mut rng, &mut obs)?;
            for a in scripted_actions(cue) {
                if env.step(a.index(), &mut rng, &mut obs)?.status.is_done() {
                    break;
                }
            }
            let s = env.summary();
            let end = env.pose();
            println!(
                "{name}, cue {}: {} after {} decisions, passed {}, ended at ({:.1}, {:.1})",
                cue.name(),
                s.outcome.map_or("running", |o| o.name()),
                s.length,
                s.passing_side.and_then(Side::from_route).map_or("-", Side::name),
                end.x,
                end.y,
            );
        }
    }
    Ok(())
}

/// Breadth-first search from the start box centre (mean heading), noise off.
pub fn search() -> ToolResult {
    let task = TaskConfig::noise_free();
    let start = bfs::mean_start(&task);
    let t = Instant::now();
    let found = bfs::search(&task, start, &bfs::BfsConfig::default())?;
    println!(
        "bfs: {} nodes expanded in {:.2?}",
        found.expanded,
        t.elapsed()
    );
    for cue in [Side::Left, Side::Right] {
        match found.for_cue(cue.route()) {
            Some(actions) => {
                let code: String = actions.iter().map(|a| ["L", "F", "R"][a.index()]).collect();
                println!("cue {}: {} decisions: {code}", cue.name(), actions.len());
            }
            None => println!("cue {}: no success found", cue.name()),
        }
    }
    Ok(())
}

/// Times decisions under a uniformly random policy, noise on, trajectory recording on.
pub fn bench() -> ToolResult {
    let config = TaskConfig {
        trajectory: TrajectoryRecording::Decisions,
        ..TaskConfig::default()
    };
    let mut env = TMaze::new(config)?;
    let mut rng = resq::seeded_rng(0);
    let mut obs = [0.0; OBSERVATION_DIM];
    let decisions = 2_000_000;
    let mut episodes = 0usize;
    env.reset(&mut rng, &mut obs)?;
    let t = Instant::now();
    for _ in 0..decisions {
        let mask = env.allowed_actions();
        let a = mask.nth(rng.random_range(0..mask.count())).unwrap_or(1);
        if env.step(a, &mut rng, &mut obs)?.status.is_done() {
            episodes += 1;
            env.reset(&mut rng, &mut obs)?;
        }
    }
    let ns = t.elapsed().as_secs_f64() * 1e9 / decisions as f64;
    println!("{decisions} decisions ({episodes} episodes): {ns:.0} ns per decision (incl. resets)");
    Ok(())
}
