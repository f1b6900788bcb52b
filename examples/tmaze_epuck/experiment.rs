//! One learning run of the paper's experiment (or of its K-route family): train a
//! FittedQ agent on the e-puck task, log every episode, then evaluate it greedily per
//! route.

use std::time::{Duration, Instant};

use resq::{EpsilonSchedule, FittedQ, FittedQConfig, ReservoirConfig, Status};

use crate::epuck::Pose;
use crate::task::{Outcome, TMaze, TaskConfig, TrajectoryRecording};

/// Decisions per bin of the goal counts (paper Fig. 5).
pub const BIN: u64 = 2_000;

/// The network the agent's critic uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, clap::ValueEnum)]
pub enum Condition {
    /// The paper's reservoir (ρ = 0.9, α = 0.1).
    Esn,
    /// W = 0, everything else unchanged (paper Fig. 5(b)).
    Memoryless,
    /// W = 0 and α = 1: a feedforward network of the current input.
    Feedforward,
}

impl Condition {
    /// Name in files and tables.
    pub fn name(self) -> &'static str {
        match self {
            Condition::Esn => "esn",
            Condition::Memoryless => "memoryless",
            Condition::Feedforward => "feedforward",
        }
    }

    /// The critic's reservoir for this condition.
    pub fn reservoir(self, base: &ReservoirConfig) -> ReservoirConfig {
        match self {
            Condition::Esn => base.clone(),
            Condition::Memoryless => ReservoirConfig {
                spectral_radius: 0.0,
                ..base.clone()
            },
            Condition::Feedforward => ReservoirConfig {
                spectral_radius: 0.0,
                leak_rate: 1.0,
                ..base.clone()
            },
        }
    }
}

/// Everything one run needs.
#[derive(Debug, Clone)]
pub struct RunSpec {
    pub condition: Condition,
    pub run: usize,
    pub agent: FittedQConfig,
    pub task: TaskConfig,
    pub decisions: u64,
    pub eval_episodes: usize,
    /// Record trajectories and reservoir states for the Fig. 6 plots.
    pub record_figures: bool,
}

/// The paper's agent settings with the ε schedule stretched to `decisions` (the paper's
/// schedule ends at 330 000).
pub fn agent_config(decisions: u64, seed: u64) -> FittedQConfig {
    let paper = EpsilonSchedule::paper();
    let scale = decisions as f64 / 330_000.0;
    let mut switches: Vec<u64> = paper
        .switches()
        .iter()
        .map(|&s| (s as f64 * scale).round() as u64)
        .collect();
    for i in 1..switches.len() {
        switches[i] = switches[i].max(switches[i - 1] + 1);
    }
    FittedQConfig {
        epsilon: EpsilonSchedule::new(paper.values().to_vec(), switches)
            .expect("scaled schedule is valid"),
        seed,
        ..FittedQConfig::paper()
    }
}

/// One row of `episodes.csv`. Cues and routes are route indices (K = 2: 0 left, 1 right).
#[derive(Debug, Clone, Copy)]
pub struct EpisodeRow {
    pub start_decision: u64,
    pub cue: usize,
    pub outcome: Outcome,
    pub length: usize,
    pub passing_side: Option<usize>,
}

/// A robot path for Fig. 6(a).
#[derive(Debug, Clone)]
pub struct Trajectory {
    /// Which learning stage (index into [`STAGES`]).
    pub stage: usize,
    pub cue: usize,
    pub outcome: Outcome,
    pub path: Vec<Pose>,
}

/// Reservoir states of late greedy episodes for Fig. 6(b/c), cue steps dropped.
#[derive(Debug, Clone, Default)]
pub struct StateTrace {
    /// Row-major, `units` per decision.
    pub states: Vec<f64>,
    pub units: usize,
    /// Cue (route index) of each row's episode.
    pub cues: Vec<usize>,
    /// Row index at which each episode starts.
    pub episode_starts: Vec<usize>,
    /// Robot position at each row.
    pub positions: Vec<(f64, f64)>,
}

/// Learning stages (fractions of the run) at which Fig. 6(a) paths are recorded.
pub const STAGES: [f64; 4] = [0.0, 0.3, 0.65, 0.97];
/// Paths recorded per stage.
pub const PATHS_PER_STAGE: usize = 8;

/// What one run produced.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub condition: Condition,
    pub run: usize,
    pub seed: u64,
    pub episodes: Vec<EpisodeRow>,
    /// Goals per bin, per cue (K = 2: `[left, right]`).
    pub goals: Vec<Vec<u32>>,
    /// Greedy success rate after training, per cue.
    pub greedy_success: Vec<f64>,
    pub trajectories: Vec<Trajectory>,
    pub states: Option<StateTrace>,
    pub wall: Duration,
    pub refit_time: Duration,
    pub trained: resq::TrainedAgent,
}

/// Trains, logs and evaluates one agent. `progress` is told every finished episode's
/// length.
pub fn run(spec: &RunSpec, progress: &(dyn Fn(u64) + Sync)) -> resq::Result<RunResult> {
    let started = Instant::now();
    let task = TaskConfig {
        trajectory: if spec.record_figures {
            TrajectoryRecording::Decisions
        } else {
            TrajectoryRecording::Off
        },
        ..spec.task.clone()
    };
    let mut env = TMaze::new(task)?;
    let mut agent = FittedQ::new(spec.agent.clone(), &env)?;
    let routes = spec.task.routes();
    let bins = spec.decisions.div_ceil(BIN) as usize;
    let mut goals = vec![vec![0u32; routes]; bins];
    let mut episodes = Vec::new();
    let mut trajectories = Vec::new();
    let stage_starts: Vec<u64> = STAGES
        .iter()
        .map(|f| (f * spec.decisions as f64) as u64)
        .collect();
    let mut refit_time = Duration::ZERO;
    while agent.decisions() < spec.decisions {
        let start_decision = agent.decisions();
        let summary = agent.run_episode(&mut env, &mut ())?;
        refit_time += summary.timings.refit;
        let ep = env.summary();
        let outcome = ep.outcome.unwrap_or(Outcome::Timeout);
        let end = start_decision + ep.length as u64 - 1;
        if outcome == Outcome::Success && end < spec.decisions {
            goals[(end / BIN) as usize][ep.cue] += 1;
        }
        episodes.push(EpisodeRow {
            start_decision,
            cue: ep.cue,
            outcome,
            length: ep.length,
            passing_side: ep.passing_side,
        });
        if spec.record_figures {
            let stage = stage_starts
                .iter()
                .rposition(|&s| start_decision >= s)
                .unwrap_or(0);
            // The same number of paths per cue in every stage.
            let recorded = trajectories
                .iter()
                .filter(|t: &&Trajectory| t.stage == stage && t.cue == ep.cue)
                .count();
            if recorded < (PATHS_PER_STAGE / routes).max(1) {
                trajectories.push(Trajectory {
                    stage,
                    cue: ep.cue,
                    outcome,
                    path: env.trajectory().to_vec(),
                });
            }
        }
        progress(ep.length as u64);
    }

    let per_cue = spec.eval_episodes / routes;
    let greedy_success = (0..routes)
        .map(|cue| greedy_rate(&agent, &spec.task, cue, per_cue, spec.agent.seed))
        .collect::<resq::Result<Vec<f64>>>()?;
    let states = if spec.record_figures {
        Some(trace_states(&agent, &spec.task, spec.agent.seed)?)
    } else {
        None
    };
    Ok(RunResult {
        condition: spec.condition,
        run: spec.run,
        seed: spec.agent.seed,
        episodes,
        goals,
        greedy_success,
        trajectories,
        states,
        wall: started.elapsed(),
        refit_time,
        trained: agent.trained(),
    })
}

/// The decision at which the schedule's last phase starts.
pub fn last_phase_start(schedule: &EpsilonSchedule) -> u64 {
    let switches = schedule.switches();
    let phases = schedule.values().len();
    if phases >= 2 { switches[phases - 2] } else { 0 }
}

/// Per cue, the success rate of the episodes that started at or after `from` (NaN for a
/// cue with no such episode).
pub fn final_phase_success(episodes: &[EpisodeRow], routes: usize, from: u64) -> Vec<f64> {
    let mut counts = vec![(0u32, 0u32); routes];
    for e in episodes.iter().filter(|e| e.start_decision >= from) {
        counts[e.cue].0 += u32::from(e.outcome == Outcome::Success);
        counts[e.cue].1 += 1;
    }
    counts
        .iter()
        .map(|&(wins, all)| f64::from(wins) / f64::from(all))
        .collect()
}

/// Greedy (ε = 0) success rate over `episodes` episodes with the cue fixed.
fn greedy_rate(
    agent: &FittedQ,
    task: &TaskConfig,
    cue: usize,
    episodes: usize,
    seed: u64,
) -> resq::Result<f64> {
    let mut env = TMaze::new(TaskConfig {
        cue: Some(cue),
        trajectory: TrajectoryRecording::Off,
        ..task.clone()
    })?;
    let mut rng = resq::seeded_rng(seed ^ 0x5eed_0000_0000 ^ cue as u64);
    let eval = agent.policy().evaluate(&mut env, episodes, &mut rng)?;
    Ok(eval.success_rate())
}

/// Reservoir states over 5 greedy episodes per cue (cues in turn), cue steps excluded.
fn trace_states(agent: &FittedQ, task: &TaskConfig, seed: u64) -> resq::Result<StateTrace> {
    let units = agent.reservoir().units();
    let mut trace = StateTrace {
        units,
        ..StateTrace::default()
    };
    let mut rng = resq::seeded_rng(seed ^ 0x0000_face_0000);
    let mut states = Vec::new();
    for i in 0..5 * task.routes() {
        let cue = i % task.routes();
        let mut env = TMaze::new(TaskConfig {
            cue: Some(cue),
            trajectory: TrajectoryRecording::Decisions,
            ..task.clone()
        })?;
        states.clear();
        let report = agent
            .policy()
            .episode(&mut env, &mut rng, Some(&mut states))?;
        debug_assert!(report.status != Status::Running);
        // trajectory()[k + 1] is the pose after decision k.
        let path = env.trajectory();
        trace.episode_starts.push(trace.cues.len());
        for k in task.forced_steps..report.length {
            trace
                .states
                .extend_from_slice(&states[k * units..(k + 1) * units]);
            trace.cues.push(cue);
            let pose = path.get(k + 1).copied().unwrap_or_else(|| env.pose());
            trace.positions.push((pose.x, pose.y));
        }
    }
    Ok(trace)
}
