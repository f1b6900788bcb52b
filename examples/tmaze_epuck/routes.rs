//! The K-route task's checks and its steering controller: a closed-loop controller that
//! knows the true pose and drives to the cued route's lane through waypoints, used to
//! show every route can be taken (noise on) and to test the collision and route rules.

use crate::arena::Arena;
use crate::epuck::Pose;
use crate::task::Action;

/// Heading error beyond which the controller turns instead of going forward, radians.
const TURN_THRESHOLD: f64 = 0.22;

/// Waypoints to route `route` of a lanes arena (K ≥ 3): the corridor exit, a point above
/// the lane, and the goal strip below it.
pub fn waypoints(arena: &Arena, route: usize) -> [(f64, f64); 3] {
    let x = arena.route_centre(route);
    let exit = arena.obstacles[0].y_min;
    let band_top = arena.band.1;
    [
        (0.0, exit - 4.0),
        (x, band_top + 12.0),
        (x, arena.goal.y_min + 2.0),
    ]
}

/// The action that steers `pose` towards the first waypoint of `route` it has not yet
/// reached (within 6 cm, or passed in y).
pub fn steer(arena: &Arena, route: usize, pose: Pose) -> Action {
    let points = waypoints(arena, route);
    let target = points
        .iter()
        .find(|&&(x, y)| pose.y > y + 0.5 && ((pose.x - x).powi(2) + (pose.y - y).powi(2)) > 36.0)
        .copied()
        .unwrap_or(points[2]);
    let bearing = (target.1 - pose.y).atan2(target.0 - pose.x);
    let error = (bearing - pose.theta + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
        - std::f64::consts::PI;
    if error > TURN_THRESHOLD {
        Action::Left
    } else if error < -TURN_THRESHOLD {
        Action::Right
    } else {
        Action::Forward
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arena::{CORRIDOR_HALF_WIDTH, MAX_ROUTES};
    use crate::bfs::{self, BfsConfig};
    use crate::task::{CueEncoding, EPISODE_LIMITS, Outcome, TMaze, TaskConfig};
    use resq::{Environment, Status};

    fn noise_free(routes: usize) -> TaskConfig {
        let mut task = TaskConfig::with_routes(routes).unwrap();
        task.robot.slip = 0.0;
        task.sensors.noise_std = 0.0;
        task
    }

    /// Runs `env` with the steering controller for `route` (forced steps forward) until
    /// the episode ends; returns the status and the decisions taken.
    fn drive(env: &mut TMaze, route: usize, seed: u64) -> (Status, usize) {
        let mut rng = resq::seeded_rng(seed);
        let mut obs = vec![0.0; env.observation_dim()];
        env.reset(&mut rng, &mut obs).unwrap();
        loop {
            let a = if env.is_forced() {
                Action::Forward
            } else {
                steer(&env.config().arena, route, env.pose())
            };
            let step = env.step(a.index(), &mut rng, &mut obs).unwrap();
            if step.status.is_done() {
                return (step.status, env.decisions());
            }
        }
    }

    #[test]
    fn shortest_paths_per_route_are_within_15_percent_and_set_the_episode_limit() {
        for (k, &limit) in EPISODE_LIMITS.iter().enumerate().skip(3) {
            let task = noise_free(k);
            let start = bfs::mean_start(&task);
            let bfs_config = BfsConfig {
                max_decisions: 100,
                ..BfsConfig::default()
            };
            let found = bfs::search(&task, start, &bfs_config).unwrap();
            let lengths: Vec<usize> = (0..k)
                .map(|r| {
                    found
                        .for_cue(r)
                        .unwrap_or_else(|| panic!("K {k} route {r}"))
                        .len()
                })
                .collect();
            let (min, max) = (
                *lengths.iter().min().unwrap(),
                *lengths.iter().max().unwrap(),
            );
            assert!(max as f64 <= 1.15 * min as f64, "K {k}: {lengths:?}");
            assert_eq!(
                limit,
                (max as f64 * 60.0 / 25.0).round() as usize,
                "K {k}: {lengths:?}"
            );
            // Each sequence, replayed in the task from the same pose, takes its route.
            for (r, actions) in found.routes.iter().enumerate() {
                let mut env = TMaze::new(TaskConfig {
                    cue: Some(r),
                    ..task.clone()
                })
                .unwrap();
                let mut rng = resq::seeded_rng(0);
                let mut obs = vec![0.0; env.observation_dim()];
                env.reset(&mut rng, &mut obs).unwrap();
                env.set_pose_for_test(start);
                let mut status = Status::Running;
                for (d, a) in actions.as_ref().unwrap().iter().enumerate() {
                    status = env.step(a.index(), &mut rng, &mut obs).unwrap().status;
                    // The cue's 3 decisions and 5 more: still inside the start corridor,
                    // so no route can have diverged from another yet.
                    if d < task.forced_steps + 5 {
                        let p = env.pose();
                        assert!(
                            p.y > task.arena.obstacles[0].y_min,
                            "K {k} route {r}: {p:?}"
                        );
                        assert!(p.x.abs() < CORRIDOR_HALF_WIDTH, "K {k} route {r}: {p:?}");
                    }
                }
                assert_eq!(
                    status,
                    Status::Terminated { success: true },
                    "K {k} route {r}"
                );
                assert_eq!(env.passing_side(), Some(r));
            }
        }
    }

    #[test]
    fn no_path_leaves_the_corridor_within_5_decisions_after_the_cue() {
        // Independent of any controller: the start box's lowest centre is 31 cm above the
        // corridor exit; 3 slow steps and 5 forward ones cover at most 3 · 2.27 + 5 · 4.53.
        for k in 3..=MAX_ROUTES {
            let arena = Arena::with_routes(k).unwrap();
            let exit = arena.obstacles[0].y_min;
            assert!(arena.start.y_min - exit - 3.0 * 2.267 - 5.0 * 4.534 > 0.0);
        }
    }

    #[test]
    fn the_steering_controller_takes_every_route_with_noise_on() {
        for (k, &limit) in EPISODE_LIMITS.iter().enumerate().skip(3) {
            let task = TaskConfig::with_routes(k).unwrap();
            let mut env = TMaze::new(task).unwrap();
            for route in 0..k {
                for seed in 0..20 {
                    env.set_next_cue(Some(route));
                    let (status, length) = drive(&mut env, route, seed);
                    assert_eq!(
                        status,
                        Status::Terminated { success: true },
                        "K {k} route {route} seed {seed}: {:?} after {length}",
                        env.pose()
                    );
                    assert_eq!(env.passing_side(), Some(route));
                    assert!(length <= limit);
                }
            }
        }
    }

    #[test]
    fn a_wrong_lane_is_neither_reward_nor_end_and_failure_with_the_flag() {
        for k in 3..=MAX_ROUTES {
            for cue in 0..k {
                let taken = (cue + 1) % k;
                let mut env = TMaze::new(TaskConfig {
                    cue: Some(cue),
                    ..noise_free(k)
                })
                .unwrap();
                let (status, _) = drive(&mut env, taken, 1);
                // In the goal strip of the wrong lane the robot can neither win nor turn
                // round: the episode runs on to the limit (or a wall).
                assert_ne!(
                    status,
                    Status::Terminated { success: true },
                    "K {k} cue {cue}"
                );
                assert_eq!(env.passing_side(), Some(taken));
                let mut env = TMaze::new(TaskConfig {
                    cue: Some(cue),
                    wrong_side_terminal: true,
                    ..noise_free(k)
                })
                .unwrap();
                let (status, _) = drive(&mut env, taken, 1);
                assert_eq!(status, Status::Terminated { success: false });
                assert_eq!(env.outcome(), Some(Outcome::WrongSide));
            }
        }
    }

    #[test]
    fn routes_and_collisions_at_every_gap() {
        let r = 3.5;
        for k in 3..=MAX_ROUTES {
            let a = Arena::with_routes(k).unwrap();
            assert_eq!(a.routes(), k);
            let y = (a.band.0 + a.band.1) / 2.0;
            let mut centres = Vec::new();
            for route in 0..k {
                let x = a.route_centre(route);
                centres.push(x);
                assert_eq!(a.band_route(x, y), Some(route), "K {k}");
                assert!(!a.collides(x, y, r), "K {k} route {route}");
                // Lane edges: a centre more than 3.5 cm from a divider or wall is clear, closer hits.
                let half = crate::arena::LANE_WIDTH / 2.0;
                assert!(!a.collides(x + half - r - 0.01, y, r));
                assert!(!a.collides(x - half + r + 0.01, y, r));
                assert!(a.collides(x + half - r + 0.01, y, r), "K {k} route {route}");
                assert!(a.collides(x - half + r - 0.01, y, r), "K {k} route {route}");
                // Above or below the band no route is read.
                assert_eq!(a.band_route(x, a.band.1 + 0.1), None);
            }
            // Route 0 is the easternmost, and lanes are a divider plus a lane apart.
            for w in centres.windows(2) {
                let pitch = crate::arena::LANE_WIDTH + crate::arena::DIVIDER_WIDTH;
                assert!((w[0] - w[1] - pitch).abs() < 1e-9, "K {k}: {centres:?}");
            }
            for &b in &a.route_bounds {
                assert_eq!(a.band_route(b, y), None);
            }
        }
    }

    #[test]
    fn cue_encodings_levels_and_one_hot() {
        for k in 2..=MAX_ROUTES {
            for cue in 0..k {
                let mut env = TMaze::new(TaskConfig {
                    cue: Some(cue),
                    ..TaskConfig::with_routes(k).unwrap()
                })
                .unwrap();
                let mut obs = vec![0.0; 9];
                env.reset(&mut resq::seeded_rng(0), &mut obs).unwrap();
                let level = 1.5 - 3.0 * cue as f64 / (k - 1) as f64;
                assert!(
                    (obs[8] - level).abs() < 1e-12,
                    "K {k} cue {cue}: {}",
                    obs[8]
                );
                assert!((-1.5..=1.5).contains(&obs[8]));
                let mut env = TMaze::new(TaskConfig {
                    cue: Some(cue),
                    cue_encoding: CueEncoding::OneHot,
                    ..TaskConfig::with_routes(k).unwrap()
                })
                .unwrap();
                assert_eq!(env.observation_dim(), 8 + k);
                let mut obs = vec![0.0; 8 + k];
                let mut rng = resq::seeded_rng(0);
                env.reset(&mut rng, &mut obs).unwrap();
                let expect: Vec<f64> = (0..k).map(|r| if r == cue { 1.5 } else { 0.0 }).collect();
                assert_eq!(&obs[8..], &expect[..]);
                for _ in 0..3 {
                    env.step(Action::Forward.index(), &mut rng, &mut obs)
                        .unwrap();
                }
                assert!(
                    obs[8..].iter().all(|&v| v == 0.0),
                    "cue off after the forced steps"
                );
            }
        }
        assert!(Arena::with_routes(1).is_err() && Arena::with_routes(MAX_ROUTES + 1).is_err());
        assert!(
            TMaze::new(TaskConfig {
                cue: Some(3),
                ..TaskConfig::with_routes(3).unwrap()
            })
            .is_err()
        );
    }

    #[test]
    fn random_cues_cover_every_route_evenly() {
        let mut env = TMaze::new(TaskConfig::with_routes(4).unwrap()).unwrap();
        let mut rng = resq::seeded_rng(5);
        let mut obs = vec![0.0; 9];
        let mut counts = [0usize; 4];
        for _ in 0..2_000 {
            env.reset(&mut rng, &mut obs).unwrap();
            counts[env.cue()] += 1;
        }
        // 500 expected per route, std ≈ 19.
        assert!(
            counts.iter().all(|&c| (420..580).contains(&c)),
            "{counts:?}"
        );
    }
}
