//! The paper's experiment end to end: an e-puck learns, by fitted-Q iteration with a
//! reservoir critic, to pass an obstacle on the side a brief cue named seconds earlier;
//! a memoryless critic (W = 0) cannot.
//!
//! ```text
//! cargo run --release --example tmaze_epuck            # the paper: 2 conditions × 10 runs × 330 000 decisions
//! cargo run --release --example tmaze_epuck -- --quick # a short run, seconds
//! cargo run --release --example tmaze_epuck -- --help
//! cargo run --release --example tmaze_epuck -- --check bfs   # the task is solvable in 24–26 decisions
//! cargo run --release --example tmaze_epuck -- --routes 4    # the K-route task, K = 4
//! cargo run --release --example tmaze_epuck -- sweep         # capacity: sizes × K × seeds
//! cargo run --release --example tmaze_epuck -- sweep --shard 0/3   # one shard; then `merge`
//! ```
//!
//! A run writes `goals.csv`, `episodes.csv`, `summary.json`, `fig5.svg`,
//! `fig6_trajectories.svg` and `fig6_pca.svg` into `--out` (default `target/tmaze_epuck`);
//! `sweep` and `merge` write `trials.jsonl`, `capacity.json`, `capacity.svg` and
//! `capacity_heatmap.svg` into theirs (default `target/tmaze_sweep`).

// The simulation modules offer a little more than the driver uses (accessors the tests and
// the checks use); they are the task's API, not dead weight.
#[allow(dead_code)]
mod arena;
mod bfs;
mod capacity;
mod capacity_plots;
#[allow(dead_code)]
mod epuck;
mod experiment;
mod output;
mod plots;
#[allow(dead_code)]
mod routes;
mod store;
mod sweep;
#[allow(dead_code)]
mod task;
mod tools;

use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use epuck::SensorLayout;
use experiment::{Condition, RunResult, RunSpec};
use task::{CueEncoding, TaskConfig};

/// Reproduces Antonelo & Schrauwen, "Learning navigation attractors for mobile robots
/// with reinforcement learning and reservoir computing": the cued e-puck T-maze, ESN vs
/// memoryless critic. Defaults are the paper's settings.
#[derive(Debug, Clone, Parser)]
#[command(version, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Routes K of the task: 2 is the paper's T-maze; 3 ..= 6 are K lanes behind a start corridor
    #[arg(long, default_value_t = 2)]
    routes: usize,
    /// How the cue names the route: one input at K levels in [−1.5, 1.5], or K one-hot inputs at 1.5
    #[arg(long, value_enum, default_value_t = CueEncoding::Levels)]
    cue_encoding: CueEncoding,
    /// Independent runs per condition (seeds --seed, --seed + 1, …) [default: 10, --quick: 2]
    #[arg(long)]
    runs: Option<usize>,
    /// Decisions per run; the paper's ε schedule is stretched to fit [default: 330000, --quick: 30000]
    #[arg(long)]
    decisions: Option<u64>,
    /// Conditions to run, comma-separated: esn (ρ = 0.9), memoryless (W = 0), feedforward (W = 0, α = 1)
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "esn,memoryless"
    )]
    conditions: Vec<Condition>,
    /// Seed of run 0; run r uses seed + r (same seed across conditions)
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (runs go in parallel; results do not depend on it) [default: all cores]
    #[arg(long)]
    threads: Option<usize>,
    /// Output directory
    #[arg(long, default_value = "target/tmaze_epuck")]
    out: PathBuf,
    /// A short run that finishes in seconds: 2 runs × 30 000 decisions, 40 evaluation episodes
    #[arg(long)]
    quick: bool,
    /// Distance sensor layout: the standard e-puck ring or a frontal fan
    #[arg(long, value_enum, default_value_t = Sensors::Epuck)]
    sensors: Sensors,
    /// Reaching the goal on the wrong side: ignore it (the paper) or end the episode as a failure
    #[arg(long, value_enum, default_value_t = WrongSide::Ignore)]
    wrong_side: WrongSide,
    /// Turn off sensor noise and wheel slip
    #[arg(long)]
    noise_free: bool,
    /// Greedy evaluation episodes per agent after training (half per cue) [default: 200, --quick: 40]
    #[arg(long)]
    eval_episodes: Option<usize>,
    /// Ridge λ of the readout (the paper: plain least squares; 1e-4 keeps early refits well posed)
    #[arg(long)]
    ridge: Option<f64>,
    /// Horizon h of the h-step return
    #[arg(long, default_value_t = 40)]
    horizon: usize,
    /// Decisions between refits
    #[arg(long, default_value_t = 1_500)]
    retrain_every: u64,
    /// Sliding window of decisions whose samples each refit uses
    #[arg(long, default_value_t = 50_000)]
    window: u64,
    /// Let samples leave the window in whole refit batches instead of exactly `window`
    /// decisions after they were made (same cost on the refit schedule; fits up to one
    /// refit interval fewer decisions)
    #[arg(long)]
    batch_window: bool,
    /// Also write every trained agent as JSON (agents/CONDITION_RUN.json)
    #[arg(long)]
    save_agents: bool,
    /// No progress bar
    #[arg(long)]
    quiet: bool,
    /// Instead of learning: check the simulation (scripted controller per cue, solvability
    /// search, or the cost of one environment decision)
    #[arg(long, value_enum)]
    check: Option<Check>,
}

#[derive(Debug, Clone, clap::Subcommand)]
enum Command {
    /// The capacity sweep: reservoir sizes × K routes × seeds (shardable, resumable)
    Sweep(sweep::SweepArgs),
    /// Combine a sharded sweep's trials-<I>.jsonl files into its results
    Merge(sweep::MergeArgs),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Check {
    /// A fixed action sequence per cue, noise off and on
    Scripted,
    /// Breadth-first search for the shortest successful episodes (noise off)
    Bfs,
    /// Nanoseconds per environment decision under a random policy
    BenchEnv,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum Sensors {
    /// Standard e-puck directions
    Epuck,
    /// Frontal fan (±11.25°, ±33.75°, ±56.25°, ±78.75°)
    Fan,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum WrongSide {
    /// No reward, no end (the paper)
    Ignore,
    /// Terminal failure
    Fail,
}

/// The resolved settings of one invocation.
#[derive(Debug, Clone)]
struct Plan {
    runs: usize,
    decisions: u64,
    eval_episodes: usize,
    specs: Vec<RunSpec>,
    task: TaskConfig,
}

/// Longest run the command line accepts (memory for the episode log grows with it).
const MAX_DECISIONS: u64 = 100_000_000;
/// Most decisions of all runs together: every run's episode log (up to 12 bytes per
/// decision) stays in memory until the outputs are written.
const MAX_TOTAL_DECISIONS: u64 = 300_000_000;
/// Most greedy evaluation episodes per agent (the evaluation keeps a report per episode).
const MAX_EVAL_EPISODES: usize = 100_000;
/// Most worker threads.
const MAX_THREADS: usize = 256;
/// Most memory the learning window of the runs in flight may take, bytes.
const MAX_WINDOW_BYTES: u128 = 8 << 30;

/// `--threads`, or all cores, checked against [`MAX_THREADS`].
pub(crate) fn checked_threads(threads: Option<usize>) -> Result<usize, String> {
    let threads =
        threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    if !(1..=MAX_THREADS).contains(&threads) {
        return Err(format!(
            "--threads must be in 1 ..= {MAX_THREADS}, not {threads}"
        ));
    }
    Ok(threads)
}

/// Upper bound of one run's learning-window memory: the samples of
/// min(window, decisions) decisions (one state row each, and at most as much again in
/// kept per-bin sums), plus, with batch eviction, one (n + 1)² sum per refit batch.
fn window_bytes(agent: &resq::FittedQConfig, decisions: u64) -> u128 {
    let n = agent.reservoir.units as u128 + 1;
    let held = u128::from(agent.window.min(decisions));
    let samples = 2 * held * (n + 2) * 8;
    let batches = if agent.eviction == resq::WindowEviction::Batch {
        (held / u128::from(agent.retrain_every.max(1)) + 1) * n * n * 8
    } else {
        0
    };
    samples + batches
}

fn plan(cli: &Cli) -> Result<Plan, String> {
    let runs = cli.runs.unwrap_or(if cli.quick { 2 } else { 10 });
    let decisions = cli
        .decisions
        .unwrap_or(if cli.quick { 30_000 } else { 330_000 });
    let eval_episodes = cli
        .eval_episodes
        .unwrap_or(if cli.quick { 40 } else { 200 });
    if runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    if decisions < 2 * experiment::BIN
        || !decisions.is_multiple_of(experiment::BIN)
        || decisions > MAX_DECISIONS
    {
        return Err(format!(
            "--decisions must be a multiple of {} between {} and {MAX_DECISIONS} (goals are counted per {0}-decision bin)",
            experiment::BIN,
            2 * experiment::BIN
        ));
    }
    if cli.seed.checked_add(runs as u64).is_none() {
        return Err("--seed + --runs overflows 64 bits".into());
    }
    if cli.conditions.is_empty() {
        return Err("--conditions needs at least one condition".into());
    }
    let total = (runs as u64)
        .saturating_mul(cli.conditions.len() as u64)
        .saturating_mul(decisions);
    if total > MAX_TOTAL_DECISIONS {
        return Err(format!(
            "--runs × conditions × --decisions = {total} decisions, more than {MAX_TOTAL_DECISIONS}: every run's episode log is kept in memory (up to 12 bytes per decision)"
        ));
    }
    if !(2..=arena::MAX_ROUTES).contains(&cli.routes) {
        return Err(format!("--routes must be in 2 ..= {}", arena::MAX_ROUTES));
    }
    if eval_episodes < cli.routes || eval_episodes > MAX_EVAL_EPISODES {
        return Err(format!(
            "--eval-episodes must be in {} ..= {MAX_EVAL_EPISODES} (at least one per cue; the evaluation keeps a report per episode)",
            cli.routes
        ));
    }
    let mut task = TaskConfig {
        cue_encoding: cli.cue_encoding,
        ..TaskConfig::with_routes(cli.routes).map_err(|e| e.to_string())?
    };
    task.sensors.layout = match cli.sensors {
        Sensors::Epuck => SensorLayout::EPuck,
        Sensors::Fan => SensorLayout::FrontalFan,
    };
    task.wrong_side_terminal = cli.wrong_side == WrongSide::Fail;
    if cli.noise_free {
        task.sensors.noise_std = 0.0;
        task.robot.slip = 0.0;
    }
    task.validate().map_err(|e| e.to_string())?;
    let mut conditions: Vec<Condition> = Vec::new();
    for &c in &cli.conditions {
        if !conditions.contains(&c) {
            conditions.push(c);
        }
    }
    let mut specs = Vec::new();
    for &condition in &conditions {
        for run in 0..runs {
            let mut agent = experiment::agent_config(decisions, cli.seed + run as u64);
            agent.reservoir.inputs = task.observation_dim() + agent.actions.width();
            agent.reservoir = condition.reservoir(&agent.reservoir);
            agent.horizon = cli.horizon;
            agent.retrain_every = cli.retrain_every;
            agent.window = cli.window;
            if cli.batch_window {
                agent.eviction = resq::WindowEviction::Batch;
            }
            if let Some(lambda) = cli.ridge {
                agent.ridge.lambda = lambda;
            }
            // Before validating: the library's own checks are not meant for such sizes.
            let in_flight = cli.threads.unwrap_or(2).min(runs) as u128;
            let bytes = window_bytes(&agent, decisions).saturating_mul(in_flight);
            if bytes > MAX_WINDOW_BYTES {
                return Err(format!(
                    "--window {} with --retrain-every {}{} needs about {:.1} GiB for the runs in flight, more than {} GiB: use a smaller --window (at most --decisions is ever used) or a larger --retrain-every",
                    cli.window,
                    cli.retrain_every,
                    if cli.batch_window {
                        " --batch-window"
                    } else {
                        ""
                    },
                    bytes as f64 / (1u128 << 30) as f64,
                    MAX_WINDOW_BYTES >> 30
                ));
            }
            agent
                .validate()
                .map_err(|e| format!("agent settings: {e}"))?;
            specs.push(RunSpec {
                condition,
                run,
                agent,
                task: task.clone(),
                decisions,
                eval_episodes,
                record_figures: run == 0,
            });
        }
    }
    Ok(Plan {
        runs,
        decisions,
        eval_episodes,
        specs,
        task,
    })
}

fn progress_bar(total: u64, visible: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(
        Some(total),
        if visible {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        },
    );
    bar.set_style(
        ProgressStyle::with_template(
            "{elapsed_precise} [{bar:40}] {human_pos}/{human_len} decisions  {per_sec}  ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar
}

/// Runs every spec on `threads` workers; results come back in spec order.
fn run_all(specs: &[RunSpec], threads: usize, bar: &ProgressBar) -> Result<Vec<RunResult>, String> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("--threads {threads}: cannot start the worker threads: {e}"))?;
    let progress = |n: u64| bar.inc(n);
    pool.install(|| {
        specs
            .par_iter()
            .map(|spec| {
                experiment::run(spec, &progress)
                    .map_err(|e| format!("{} run {}: {e}", spec.condition.name(), spec.run))
            })
            .collect()
    })
}

fn write_outputs(
    out: &Path,
    plan: &Plan,
    cli: &Cli,
    results: &[RunResult],
    wall: f64,
) -> Result<Vec<output::ConditionStats>, Box<dyn std::error::Error>> {
    std::fs::create_dir_all(out)?;
    let mut conditions: Vec<Condition> = Vec::new();
    for s in &plan.specs {
        if !conditions.contains(&s.condition) {
            conditions.push(s.condition);
        }
    }
    output::write_goals(&out.join("goals.csv"), results)?;
    output::write_episodes(&out.join("episodes.csv"), results)?;
    let last_phase = experiment::last_phase_start(&plan.specs[0].agent.epsilon);
    let stats = output::condition_stats(&conditions, results, last_phase);
    let settings = serde_json::json!({
        "seed": cli.seed,
        "eval_episodes": plan.eval_episodes,
        "sensors": format!("{:?}", cli.sensors).to_lowercase(),
        "wrong_side": format!("{:?}", cli.wrong_side).to_lowercase(),
        "noise_free": cli.noise_free,
        "horizon": cli.horizon,
        "retrain_every": cli.retrain_every,
        "window": cli.window,
        "window_eviction": format!("{:?}", plan.specs[0].agent.eviction).to_lowercase(),
        "ridge_lambda": plan.specs[0].agent.ridge.lambda,
        "epsilon_switches": plan.specs[0].agent.epsilon.switches(),
        "threads": cli.threads,
    });
    output::write_summary(
        &out.join("summary.json"),
        plan.decisions,
        plan.runs,
        wall,
        settings,
        &stats,
    )?;
    let schedule = &plan.specs[0].agent.epsilon;
    let context = plots::FigureContext {
        note: if cli.quick {
            " (smoke test)".into()
        } else {
            String::new()
        },
        switches: schedule
            .switches()
            .iter()
            .copied()
            .zip(schedule.values().iter().skip(1).copied())
            .collect(),
        routes: plan.task.routes(),
    };
    plots::fig5(&out.join("fig5.svg"), &conditions, results, &context)?;
    plots::fig6_trajectories(
        &out.join("fig6_trajectories.svg"),
        &plan.task.arena,
        &conditions,
        results,
        plan.decisions,
        &context,
    )?;
    let pca_source = results
        .iter()
        .find(|r| r.condition == Condition::Esn && r.states.is_some())
        .or_else(|| results.iter().find(|r| r.states.is_some()));
    if let Some(r) = pca_source {
        let source = format!(
            "{} run {} (seed {}) after {} decisions",
            r.condition.name(),
            r.run,
            r.seed,
            plan.decisions
        );
        plots::fig6_pca(
            &out.join("fig6_pca.svg"),
            r.condition,
            &source,
            r.states.as_ref().expect("checked"),
            &context,
        )?;
    }
    if cli.save_agents {
        let dir = out.join("agents");
        std::fs::create_dir_all(&dir)?;
        for r in results {
            std::fs::write(
                dir.join(format!("{}_{}.json", r.condition.name(), r.run)),
                serde_json::to_string(&r.trained)?,
            )?;
        }
    }
    Ok(stats)
}

fn execute(cli: &Cli) -> Result<String, String> {
    let threads = checked_threads(cli.threads)?;
    let plan = plan(cli)?;
    faer::set_global_parallelism(faer::Par::Seq);
    let total: u64 = plan.specs.iter().map(|s| s.decisions).sum();
    let bar = progress_bar(total, !cli.quiet && std::io::stdout().is_terminal());
    let started = Instant::now();
    let results = run_all(&plan.specs, threads, &bar)?;
    bar.finish_and_clear();
    let wall = started.elapsed().as_secs_f64();
    let stats = write_outputs(&cli.out, &plan, cli, &results, wall)
        .map_err(|e| format!("writing {}: {e}", cli.out.display()))?;
    Ok(output::table(&stats, wall))
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Some(command) = &cli.command {
        faer::set_global_parallelism(faer::Par::Seq);
        let result = match command {
            Command::Sweep(args) => sweep::execute(args),
            Command::Merge(args) => capacity::merge_command(args),
        };
        return match result {
            Ok(report) => {
                println!("{report}");
                ExitCode::SUCCESS
            }
            Err(message) => {
                eprintln!("error: {message}");
                ExitCode::FAILURE
            }
        };
    }
    if let Some(check) = cli.check {
        let result = match check {
            Check::Scripted => tools::scripted(cli.routes),
            Check::Bfs => tools::search(cli.routes),
            Check::BenchEnv => tools::bench(cli.routes),
        };
        return match result {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        };
    }
    match execute(&cli) {
        Ok(table) => {
            println!("{table}");
            println!("outputs in {}", cli.out.display());
            ExitCode::SUCCESS
        }
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quick_run_writes_every_output() {
        let out = std::env::temp_dir().join(format!("resq_tmaze_quick_{}", std::process::id()));
        let cli = Cli::parse_from([
            "tmaze_epuck",
            "--quick",
            "--quiet",
            "--decisions",
            "12000",
            "--threads",
            "2",
            "--out",
            out.to_str().unwrap(),
        ]);
        let table = execute(&cli).expect("quick run");
        assert!(table.contains("esn") && table.contains("memoryless"));
        for file in [
            "goals.csv",
            "episodes.csv",
            "summary.json",
            "fig5.svg",
            "fig6_trajectories.svg",
            "fig6_pca.svg",
        ] {
            let len = std::fs::metadata(out.join(file))
                .unwrap_or_else(|e| panic!("{file}: {e}"))
                .len();
            assert!(len > 100, "{file} has {len} bytes");
        }
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_eq!(summary["decisions"], 12_000);
        assert_eq!(summary["runs"], 2);
        for condition in ["esn", "memoryless"] {
            for side in ["left", "right"] {
                let g = summary["conditions"][condition]["greedy_success"][side]
                    .as_f64()
                    .unwrap();
                assert!((0.0..=1.0).contains(&g), "{condition} {side}: {g}");
                assert!(
                    summary["conditions"][condition]["final_goals_per_2000"][side]["mean"].is_f64()
                );
            }
        }
        let episodes = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
        assert!(episodes.lines().count() > 100);
        let _ = std::fs::remove_dir_all(&out);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        let run = |threads: &str| {
            let out = std::env::temp_dir().join(format!(
                "resq_tmaze_threads_{threads}_{}",
                std::process::id()
            ));
            let cli = Cli::parse_from([
                "tmaze_epuck",
                "--quick",
                "--quiet",
                "--decisions",
                "4000",
                "--runs",
                "2",
                "--conditions",
                "esn",
                "--threads",
                threads,
                "--out",
                out.to_str().unwrap(),
            ]);
            let plan = plan(&cli).unwrap();
            let bar = progress_bar(1, false);
            let results = run_all(&plan.specs, threads.parse().unwrap(), &bar).unwrap();
            results
                .iter()
                .map(|r| (r.goals.clone(), r.greedy_success.clone(), r.episodes.len()))
                .collect::<Vec<_>>()
        };
        assert_eq!(run("1"), run("2"));
    }

    /// FNV-1a digest of a run's episodes (start, cue, outcome, length, route taken) and
    /// greedy success bits.
    fn digest(results: &[RunResult]) -> u64 {
        let mut bytes = Vec::new();
        for r in results {
            for e in &r.episodes {
                for v in [
                    e.start_decision,
                    e.cue as u64,
                    e.outcome as u64,
                    e.length as u64,
                    e.passing_side.map_or(9, |s| s as u64),
                ] {
                    bytes.extend_from_slice(&v.to_le_bytes());
                }
            }
            for g in &r.greedy_success {
                bytes.extend_from_slice(&g.to_bits().to_le_bytes());
            }
        }
        sweep::fnv1a(&bytes)
    }

    #[test]
    fn the_two_route_default_run_is_unchanged() {
        // Recorded at commit 1af6f5a, before the K-route task existed (its Side enum:
        // left 0, right 1, the route indices now): both conditions' 378 and 517
        // episodes of a 6 000-decision run, and their greedy success.
        const BEFORE_K_ROUTES: u64 = 0x9df1_042e_dba4_3082;
        let run = |args: &[&str]| {
            let mut full = vec![
                "tmaze_epuck",
                "--quiet",
                "--decisions",
                "6000",
                "--runs",
                "1",
                "--eval-episodes",
                "20",
            ];
            full.extend_from_slice(args);
            let plan = plan(&Cli::parse_from(full)).unwrap();
            let results = run_all(&plan.specs, 1, &progress_bar(1, false)).unwrap();
            assert_eq!(results[0].episodes.len(), 378);
            assert_eq!(results[1].episodes.len(), 517);
            digest(&results)
        };
        assert_eq!(run(&[]), BEFORE_K_ROUTES);
        assert_eq!(
            run(&["--routes", "2", "--cue-encoding", "levels"]),
            BEFORE_K_ROUTES
        );
    }

    #[test]
    fn k_route_runs_learn_every_route_input_and_report_per_route() {
        for (routes, encoding, inputs) in [("3", "levels", 10), ("4", "one-hot", 13)] {
            let cli = Cli::parse_from([
                "tmaze_epuck",
                "--quiet",
                "--decisions",
                "4000",
                "--runs",
                "1",
                "--conditions",
                "esn",
                "--routes",
                routes,
                "--cue-encoding",
                encoding,
                "--eval-episodes",
                "8",
            ]);
            let plan = plan(&cli).unwrap();
            assert_eq!(plan.specs[0].agent.reservoir.inputs, inputs);
            let k: usize = routes.parse().unwrap();
            assert_eq!(plan.task.max_decisions, task::EPISODE_LIMITS[k]);
            let results = run_all(&plan.specs, 1, &progress_bar(1, false)).unwrap();
            let r = &results[0];
            assert_eq!(r.greedy_success.len(), k);
            assert!(r.goals.iter().all(|g| g.len() == k));
            let mut seen = vec![false; k];
            for e in &r.episodes {
                seen[e.cue] = true;
                assert!(e.passing_side.is_none_or(|p| p < k));
                assert!(e.length <= task::EPISODE_LIMITS[k]);
            }
            assert!(seen.iter().all(|&s| s), "every cue is drawn");
        }
    }

    #[test]
    fn bad_arguments_are_errors_not_panics() {
        for args in [
            vec!["--runs", "0"],
            vec!["--decisions", "10"],
            vec!["--eval-episodes", "1"],
            vec!["--ridge=-1"],
            vec!["--decisions", "5001"],
            vec!["--seed", "18446744073709551615"],
            vec!["--retrain-every", "10", "--batch-window"],
            vec!["--threads", "0"],
            vec!["--routes", "1"],
            vec!["--routes", "7"],
            vec!["--routes", "4", "--eval-episodes", "3"],
        ] {
            let mut full = vec!["tmaze_epuck", "--quiet"];
            full.extend(args.iter());
            let cli = Cli::try_parse_from(&full).expect("parses");
            assert!(execute(&cli).is_err(), "{args:?} should be rejected");
        }
        assert!(Cli::try_parse_from(["tmaze_epuck", "--conditions", "bogus"]).is_err());
    }

    #[test]
    fn runs_that_would_not_fit_are_refused_up_front_naming_the_flag() {
        // Each of these aborted or ran out of memory before the bounds existed.
        for (args, flag) in [
            (vec!["--runs", "1000000000"], "--runs"),
            (vec!["--runs", "18446744073709551615"], "--runs"),
            (vec!["--eval-episodes", "1000000000000"], "--eval-episodes"),
            (
                vec![
                    "--window",
                    "18446744073709551615",
                    "--retrain-every",
                    "1",
                    "--batch-window",
                ],
                "--window",
            ),
            (vec!["--threads", "100000"], "--threads"),
        ] {
            let mut full = vec![
                "tmaze_epuck",
                "--quiet",
                "--out",
                "/nonexistent/never/written",
            ];
            full.extend(args.iter());
            let started = Instant::now();
            let err = execute(&Cli::try_parse_from(&full).expect("parses")).unwrap_err();
            assert!(err.contains(flag), "{args:?}: {err}");
            assert!(
                started.elapsed().as_secs_f64() < 5.0,
                "{args:?} was refused late"
            );
        }
        // The paper's own settings stay well inside the bounds.
        let paper = plan(&Cli::parse_from(["tmaze_epuck"])).unwrap();
        assert_eq!(paper.specs.len(), 20);
    }
}
