//! Breadth-first solvability search: over noise-free kinematics, from one start pose,
//! the shortest action sequences that reach the goal after taking each route.
//!
//! Poses are pruned on a grid (default 0.5 cm × 0.5 cm × 2°, times the route seen
//! so far): of all sequences reaching a cell, only the first one found is expanded.
//! The search is therefore exact up to that discretization: it may miss a shorter
//! sequence whose pose was merged into a cell reached by a worse one, so the lengths it
//! reports are upper bounds that tighten as the cells shrink.

use crate::epuck::{Kinematic, Pose, Primitive, positive};
use crate::task::{Action, TaskConfig, World};

/// Grid and limits of the search.
///
/// | field | default | range | meaning |
/// |---|---|---|---|
/// | `cell_cm` | 0.5 | > 0 | position cell edge, cm |
/// | `cell_deg` | 2 | > 0 | heading cell width, degrees |
/// | `max_decisions` | 60 | ≥ forced | depth limit, forced decisions included |
#[derive(Debug, Clone, PartialEq)]
pub struct BfsConfig {
    /// Position cell edge, cm.
    pub cell_cm: f64,
    /// Heading cell width, degrees.
    pub cell_deg: f64,
    /// Deepest episode length searched, forced decisions included.
    pub max_decisions: usize,
}

impl Default for BfsConfig {
    fn default() -> Self {
        BfsConfig {
            cell_cm: 0.5,
            cell_deg: 2.0,
            max_decisions: 60,
        }
    }
}

/// What the search found.
#[derive(Debug, Clone, PartialEq)]
pub struct BfsResult {
    /// Per route (index = cue), the shortest successful sequence (forced decisions
    /// included, as `Forward`), if any.
    pub routes: Vec<Option<Vec<Action>>>,
    /// Search nodes expanded.
    pub expanded: usize,
}

impl BfsConfig {
    /// Checks the fields against the ranges in the table above.
    ///
    /// # Errors
    ///
    /// [`resq::Error::InvalidParameter`] naming the first bad field.
    pub fn validate(&self) -> resq::Result<()> {
        positive("bfs.cell_cm", self.cell_cm)?;
        positive("bfs.cell_deg", self.cell_deg)?;
        Ok(())
    }
}

impl BfsResult {
    /// The sequence for route `cue`.
    pub fn for_cue(&self, cue: usize) -> Option<&[Action]> {
        self.routes.get(cue).and_then(|r| r.as_deref())
    }
}

/// Breadth-first search from `start` in the noise-free world of `task` (its slip and
/// sensor noise are ignored; goal, collisions, forced steps and passing side are as in
/// the task). Success means: centre in the goal box at the end of a decision, having
/// taken the cued route. A search deeper than 2³² nodes stops early.
///
/// # Errors
///
/// [`resq::Error::InvalidParameter`] from [`TaskConfig::validate`] or
/// [`BfsConfig::validate`].
pub fn search(task: &TaskConfig, start: Pose, bfs: &BfsConfig) -> resq::Result<BfsResult> {
    task.validate()?;
    bfs.validate()?;
    Ok(run(task, start, bfs))
}

fn run(task: &TaskConfig, start: Pose, bfs: &BfsConfig) -> BfsResult {
    let world = World::new(task);
    let arena = world.arena();
    let mut result = BfsResult {
        routes: vec![None; task.routes()],
        expanded: 0,
    };

    // Forced slow-forward decisions, no branching.
    let mut state = Kinematic::new(start);
    let mut side = None;
    let slow = world.speeds(Primitive::SlowForward);
    for _ in 0..task.forced_steps {
        if world.run_primitive(&mut state, &mut side, slow, None, None) {
            return result;
        }
    }

    let grid = Grid::new(task, bfs);
    let mut visited = vec![0u64; grid.cells.div_ceil(64)];
    // Every node's parent and action, so sequences can be rebuilt; layers hold states.
    let mut parents: Vec<(u32, u8)> = vec![(u32::MAX, 0)];
    let mut layer = vec![(0u32, state, side)];
    let mut next = Vec::new();
    let mut depth = task.forced_steps;
    while depth < bfs.max_decisions
        && !layer.is_empty()
        && result.routes.iter().any(Option::is_none)
    {
        depth += 1;
        for &(id, state, side) in &layer {
            result.expanded += 1;
            for action in Action::ALL {
                let mut s = state;
                let mut sd = side;
                if world.run_primitive(
                    &mut s,
                    &mut sd,
                    world.speeds(action.primitive()),
                    None,
                    None,
                ) {
                    continue;
                }
                let Some(cell) = grid.cell(&s.pose, sd) else {
                    continue;
                };
                if visited[cell / 64] & (1 << (cell % 64)) != 0 {
                    continue;
                }
                visited[cell / 64] |= 1 << (cell % 64);
                let Ok(new_id) = u32::try_from(parents.len()) else {
                    return result;
                };
                parents.push((id, action.index() as u8));
                if arena.in_goal(s.pose.x, s.pose.y) {
                    let Some(slot) = sd.map(|r| &mut result.routes[r]) else {
                        continue;
                    };
                    if slot.is_none() {
                        *slot = Some(rebuild(&parents, new_id, task.forced_steps));
                    }
                    // A success ends the episode: no need to expand it further.
                    continue;
                }
                next.push((new_id, s, sd));
            }
        }
        std::mem::swap(&mut layer, &mut next);
        next.clear();
    }
    result
}

/// The start box centre with the mean heading jitter: where the search starts.
pub fn mean_start(task: &TaskConfig) -> Pose {
    let s = &task.arena.start;
    let heading = task.start_heading_deg + task.start_heading_jitter_deg / 2.0;
    Pose::new(
        (s.x_min + s.x_max) / 2.0,
        (s.y_min + s.y_max) / 2.0,
        heading.to_radians(),
    )
}

fn rebuild(parents: &[(u32, u8)], mut id: u32, forced: usize) -> Vec<Action> {
    let mut actions = Vec::new();
    while id != 0 {
        let (parent, action) = parents[id as usize];
        actions.push(Action::from_index(action as usize).unwrap_or(Action::Forward));
        id = parent;
    }
    actions.extend(std::iter::repeat_n(Action::Forward, forced));
    actions.reverse();
    actions
}

/// The pruning grid: interior × headings × {no route yet, route 0, …, route K − 1}.
struct Grid {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    inv_deg: f64,
    nx: usize,
    ny: usize,
    nt: usize,
    cells: usize,
}

impl Grid {
    fn new(task: &TaskConfig, bfs: &BfsConfig) -> Self {
        let w = &task.arena.interior;
        let nx = ((w.x_max - w.x_min) / bfs.cell_cm).ceil() as usize + 1;
        let ny = ((w.y_max - w.y_min) / bfs.cell_cm).ceil() as usize + 1;
        let nt = (360.0 / bfs.cell_deg).ceil() as usize;
        Grid {
            x0: w.x_min,
            y0: w.y_min,
            inv_cell: 1.0 / bfs.cell_cm,
            inv_deg: 1.0 / bfs.cell_deg,
            nx,
            ny,
            nt,
            cells: nx * ny * nt * (task.routes() + 1),
        }
    }

    fn cell(&self, p: &Pose, side: Option<usize>) -> Option<usize> {
        let ix = ((p.x - self.x0) * self.inv_cell).floor();
        let iy = ((p.y - self.y0) * self.inv_cell).floor();
        if ix < 0.0 || iy < 0.0 {
            return None;
        }
        let (ix, iy) = (ix as usize, iy as usize);
        if ix >= self.nx || iy >= self.ny {
            return None;
        }
        let it =
            ((p.theta.to_degrees().rem_euclid(360.0) * self.inv_deg) as usize).min(self.nt - 1);
        let is = side.map_or(0, |r| r + 1);
        Some(((is * self.nt + it) * self.ny + iy) * self.nx + ix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arena::Side;
    use crate::task::{OBSERVATION_DIM, TMaze};
    use resq::{Environment, Status};

    use super::mean_start as start;

    #[test]
    fn shortest_successes_take_24_to_26_decisions_on_both_sides() {
        let task = TaskConfig::noise_free();
        let start = start(&task);
        let t = std::time::Instant::now();
        let found = search(&task, start, &BfsConfig::default()).unwrap();
        eprintln!("bfs: {} nodes in {:?}", found.expanded, t.elapsed());
        for cue in [Side::Left, Side::Right] {
            let actions = found.for_cue(cue.route()).expect("a solution");
            eprintln!("{cue:?}: {} decisions", actions.len());
            assert!(
                (24..=26).contains(&actions.len()),
                "{cue:?}: {}",
                actions.len()
            );
            // Replaying the sequence in the real task (noise off, same start) succeeds.
            let mut env = TMaze::new(TaskConfig {
                cue: Some(cue.route()),
                ..task.clone()
            })
            .unwrap();
            let mut rng = resq::seeded_rng(0);
            let mut obs = [0.0; OBSERVATION_DIM];
            env.reset(&mut rng, &mut obs).unwrap();
            // Put the robot exactly at the search's start pose.
            env.set_pose_for_test(start);
            let mut status = Status::Running;
            for a in actions {
                status = env.step(a.index(), &mut rng, &mut obs).unwrap().status;
            }
            assert_eq!(status, Status::Terminated { success: true }, "{cue:?}");
        }
    }

    #[test]
    fn bad_grids_are_rejected() {
        let task = TaskConfig::noise_free();
        let bad = BfsConfig {
            cell_cm: 0.0,
            ..BfsConfig::default()
        };
        let err = search(&task, start(&task), &bad);
        assert!(matches!(
            err,
            Err(resq::Error::InvalidParameter {
                name: "bfs.cell_cm",
                ..
            })
        ));
    }
}
