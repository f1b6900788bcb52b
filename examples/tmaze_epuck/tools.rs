//! Checks of the simulation itself, behind command-line flags: a scripted controller,
//! the breadth-first solvability search, and the cost of one environment decision; each
//! for the task with `routes` routes.

use std::time::Instant;

use rand::RngExt;
use resq::Environment;

use crate::arena::Side;
use crate::bfs;
use crate::output::route_name;
use crate::routes::steer;
use crate::task::{Action, TMaze, TaskConfig, TrajectoryRecording, scripted_actions};

type ToolResult = Result<(), Box<dyn std::error::Error>>;

/// Runs the scripted controller once per cue, noise off and on, and prints the outcomes:
/// for K = 2 the fixed action sequence, else the steering controller.
pub fn scripted(routes: usize) -> ToolResult {
    let noisy = TaskConfig::with_routes(routes)?;
    let mut quiet = noisy.clone();
    quiet.robot.slip = 0.0;
    quiet.sensors.noise_std = 0.0;
    for (name, config) in [("noise off", quiet), ("noise on", noisy)] {
        let mut env = TMaze::new(config)?;
        let mut rng = resq::seeded_rng(0);
        let mut obs = vec![0.0; env.observation_dim()];
        for cue in 0..routes {
            env.set_next_cue(Some(cue));
            env.reset(&mut rng, &mut obs)?;
            let fixed = Side::from_route(cue)
                .filter(|_| routes == 2)
                .map(scripted_actions);
            for k in 0.. {
                let a = match &fixed {
                    Some(actions) => actions.get(k).copied().unwrap_or(Action::Forward),
                    None if env.is_forced() => Action::Forward,
                    None => steer(&env.config().arena, cue, env.pose()),
                };
                if env.step(a.index(), &mut rng, &mut obs)?.status.is_done() {
                    break;
                }
            }
            let s = env.summary();
            let end = env.pose();
            println!(
                "{name}, cue {}: {} after {} decisions, passed {}, ended at ({:.1}, {:.1})",
                route_name(cue, routes),
                s.outcome.map_or("running", |o| o.name()),
                s.length,
                s.passing_side.map_or("-".into(), |r| route_name(r, routes)),
                end.x,
                end.y,
            );
        }
    }
    Ok(())
}

/// Breadth-first search from the start box centre (mean heading), noise off.
pub fn search(routes: usize) -> ToolResult {
    let mut task = TaskConfig::with_routes(routes)?;
    task.robot.slip = 0.0;
    task.sensors.noise_std = 0.0;
    let start = bfs::mean_start(&task);
    let t = Instant::now();
    let found = bfs::search(
        &task,
        start,
        &bfs::BfsConfig {
            max_decisions: task.max_decisions,
            ..bfs::BfsConfig::default()
        },
    )?;
    println!(
        "bfs: {} nodes expanded in {:.2?}",
        found.expanded,
        t.elapsed()
    );
    for cue in 0..routes {
        let name = route_name(cue, routes);
        match found.for_cue(cue) {
            Some(actions) => {
                let code: String = actions.iter().map(|a| ["L", "F", "R"][a.index()]).collect();
                println!("cue {name}: {} decisions: {code}", actions.len());
            }
            None => println!("cue {name}: no success found"),
        }
    }
    Ok(())
}

/// Times decisions under a uniformly random policy, noise on, trajectory recording on.
pub fn bench(routes: usize) -> ToolResult {
    let config = TaskConfig {
        trajectory: TrajectoryRecording::Decisions,
        ..TaskConfig::with_routes(routes)?
    };
    let mut env = TMaze::new(config)?;
    let mut rng = resq::seeded_rng(0);
    let mut obs = vec![0.0; env.observation_dim()];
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
