//! The capacity sweep: reservoir sizes × K routes × seeds × conditions, each trial one
//! learning run of the K-route task, sharded over processes (`--shard I/N`, Slurm job
//! arrays, Kubernetes Indexed Jobs) and resumable.
//!
//! Rules the sweep applies across sizes and K:
//! - connectivity: mean in-degree 40 (the paper's 10 % of 400 units), i.e. density
//!   `min(1, 40 / units)`, dense below 40 units;
//! - decision budget: `decisions_per_route × K` rounded up to whole 2 000-decision bins
//!   (the paper's 330 000 for K = 2 by default), the ε switch points stretched to it;
//! - greedy evaluation: `eval_per_route` episodes per route;
//! - each trial's random stream (reservoir, exploration, task) is derived from
//!   (seed, units, K, condition), so reservoirs of different sizes are independent.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use serde_json::{Value, json};

use crate::arena::MAX_ROUTES;
use crate::experiment::{self, BIN, Condition, RunSpec};
use crate::store;
use crate::task::{CueEncoding, TaskConfig};

/// Largest reservoir the sweep accepts (the readout's sums grow with units²).
pub const MAX_UNITS: usize = 2_000;
/// Most decisions per route.
pub const MAX_DECISIONS_PER_ROUTE: u64 = 5_000_000;
/// Most greedy evaluation episodes per route.
pub const MAX_EVAL_PER_ROUTE: usize = 100_000;
/// Most trials a sweep may define.
pub const MAX_TRIALS: usize = 100_000;
/// Mean in-degree of W across sizes.
pub const IN_DEGREE: f64 = 40.0;

/// `sweep` options. Defaults are the full sweep; `--quick` is a smoke test.
#[derive(Debug, Clone, clap::Args)]
pub struct SweepArgs {
    /// Reservoir sizes, comma-separated [default: 25,50,100,200,400,800; --quick: 20,40]
    #[arg(long, value_delimiter = ',')]
    pub units: Vec<usize>,
    /// Numbers of routes K, comma-separated [default: 2,3,4,6; --quick: 2,3]
    #[arg(long, value_delimiter = ',')]
    pub routes: Vec<usize>,
    /// Seeds per (size, K, condition) [default: 5, --quick: 2]
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Base seed of every trial's stream
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Conditions at every size, comma-separated
    #[arg(long, value_enum, value_delimiter = ',', default_value = "esn")]
    pub conditions: Vec<Condition>,
    /// Size of the memoryless (W = 0) floor, run at every K; 0 for none [default: 400, --quick: 40]
    #[arg(long)]
    pub floor_units: Option<usize>,
    /// Decisions per route: a trial's budget is this × K, rounded up to 2 000 [default: 165000, --quick: 15000]
    #[arg(long)]
    pub decisions_per_route: Option<u64>,
    /// Greedy evaluation episodes per route after training [default: 100, --quick: 10]
    #[arg(long)]
    pub eval_per_route: Option<usize>,
    /// Cue encoding: one input at K levels in [−1.5, 1.5], or K one-hot inputs at 1.5
    #[arg(long, value_enum, default_value_t = CueEncoding::Levels)]
    pub cue_encoding: CueEncoding,
    /// A smoke test of every output, seconds: sizes 20, 40; K 2, 3; 2 seeds; 15 000 decisions per route
    #[arg(long)]
    pub quick: bool,
    /// Output directory (shard files, sweep.json, and after `merge` the results)
    #[arg(long, default_value = "target/tmaze_sweep")]
    pub out: PathBuf,
    /// Run only the trials with index ≡ I (mod N), as "I/N" [default: SLURM_ARRAY_TASK_ID /
    /// SLURM_ARRAY_TASK_COUNT, or JOB_COMPLETION_INDEX with --shards, or all trials]
    #[arg(long)]
    pub shard: Option<String>,
    /// Number of shards when the index comes from JOB_COMPLETION_INDEX (Kubernetes Indexed Jobs)
    #[arg(long)]
    pub shards: Option<usize>,
    /// Worker threads (trials run in parallel; results do not depend on it) [default: all cores]
    #[arg(long)]
    pub threads: Option<usize>,
    /// No progress bar
    #[arg(long)]
    pub quiet: bool,
}

/// `merge` options.
#[derive(Debug, Clone, clap::Args)]
pub struct MergeArgs {
    /// The sweep's output directory
    #[arg(long, default_value = "target/tmaze_sweep")]
    pub out: PathBuf,
    /// After merging, require the same results (timing aside) as this merged directory
    /// (e.g. a one-process run of the same sweep)
    #[arg(long)]
    pub same_as: Option<PathBuf>,
    /// Merge what is recorded even if trials are missing (a progress report of a running
    /// sweep: capacity.json says which trials are missing, titles say "partial")
    #[arg(long)]
    pub allow_incomplete: bool,
}

/// A resolved sweep definition: what `sweep.json` holds and the hash covers.
#[derive(Debug, Clone, PartialEq)]
pub struct Sweep {
    pub units: Vec<usize>,
    pub routes: Vec<usize>,
    pub seeds: usize,
    pub seed: u64,
    pub conditions: Vec<Condition>,
    pub floor_units: Option<usize>,
    pub decisions_per_route: u64,
    pub eval_per_route: usize,
    pub cue_encoding: CueEncoding,
    pub quick: bool,
}

/// One trial's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trial {
    pub index: usize,
    pub units: usize,
    pub routes: usize,
    pub condition: Condition,
    /// Seed number within the sweep (0 .. seeds).
    pub seed: usize,
}

/// Which trials one process runs: index ≡ `index` (mod `count`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

fn dedup<T: PartialEq + Copy>(values: &[T]) -> Vec<T> {
    let mut out = Vec::new();
    for &v in values {
        if !out.contains(&v) {
            out.push(v);
        }
    }
    out
}

impl Sweep {
    /// The definition `args` asks for, every bound checked up front.
    ///
    /// # Errors
    ///
    /// A message naming the flag whose value is out of range.
    pub fn from_args(args: &SweepArgs) -> Result<Sweep, String> {
        let q = args.quick;
        let or = |v: &[usize], full: &[usize], quick: &[usize]| {
            if v.is_empty() {
                if q { quick.to_vec() } else { full.to_vec() }
            } else {
                dedup(v)
            }
        };
        let sweep = Sweep {
            units: or(&args.units, &[25, 50, 100, 200, 400, 800], &[20, 40]),
            routes: or(&args.routes, &[2, 3, 4, 6], &[2, 3]),
            seeds: args.seeds.unwrap_or(if q { 2 } else { 5 }),
            seed: args.seed,
            conditions: dedup(&args.conditions),
            floor_units: match args.floor_units.unwrap_or(if q { 40 } else { 400 }) {
                0 => None,
                n => Some(n),
            },
            decisions_per_route: args.decisions_per_route.unwrap_or(if q {
                15_000
            } else {
                165_000
            }),
            eval_per_route: args.eval_per_route.unwrap_or(if q { 10 } else { 100 }),
            cue_encoding: args.cue_encoding,
            quick: q,
        };
        let sizes = sweep.units.iter().chain(sweep.floor_units.iter());
        if let Some(&bad) = sizes.clone().find(|&&u| u == 0 || u > MAX_UNITS) {
            return Err(format!(
                "--units / --floor-units: {bad} is outside 1 ..= {MAX_UNITS} (the readout's sums grow with units²)"
            ));
        }
        if let Some(&bad) = sweep
            .routes
            .iter()
            .find(|&&k| !(2..=MAX_ROUTES).contains(&k))
        {
            return Err(format!("--routes: {bad} is outside 2 ..= {MAX_ROUTES}"));
        }
        if sweep.seeds == 0 || sweep.seed.checked_add(sweep.seeds as u64).is_none() {
            return Err("--seeds must be at least 1, and --seed + --seeds fit in 64 bits".into());
        }
        if sweep.conditions.is_empty() {
            return Err("--conditions needs at least one condition".into());
        }
        if !(1..=MAX_DECISIONS_PER_ROUTE).contains(&sweep.decisions_per_route) {
            return Err(format!(
                "--decisions-per-route must be in 1 ..= {MAX_DECISIONS_PER_ROUTE}"
            ));
        }
        if !(1..=MAX_EVAL_PER_ROUTE).contains(&sweep.eval_per_route) {
            return Err(format!(
                "--eval-per-route must be in 1 ..= {MAX_EVAL_PER_ROUTE}"
            ));
        }
        let trials = (sweep.units.len() * sweep.conditions.len()
            + usize::from(sweep.floor_units.is_some()))
        .saturating_mul(sweep.routes.len())
        .saturating_mul(sweep.seeds);
        if trials > MAX_TRIALS {
            return Err(format!(
                "the sweep defines {trials} trials, more than {MAX_TRIALS}: fewer --units, --routes or --seeds"
            ));
        }
        Ok(sweep)
    }

    /// Every trial in index order: sizes × K × conditions × seeds, then the memoryless
    /// floor × K × seeds.
    pub fn trials(&self) -> Vec<Trial> {
        let mut groups: Vec<(usize, Condition)> = Vec::new();
        for &units in &self.units {
            for &c in &self.conditions {
                groups.push((units, c));
            }
        }
        if let Some(units) = self.floor_units {
            groups.push((units, Condition::Memoryless));
        }
        let mut trials = Vec::new();
        for (units, condition) in groups {
            for &routes in &self.routes {
                for seed in 0..self.seeds {
                    trials.push(Trial {
                        index: trials.len(),
                        units,
                        routes,
                        condition,
                        seed,
                    });
                }
            }
        }
        trials
    }

    /// Decisions of a K-route trial.
    pub fn decisions(&self, routes: usize) -> u64 {
        (self.decisions_per_route * routes as u64)
            .div_ceil(BIN)
            .max(2)
            * BIN
    }

    /// The definition as JSON (`sweep.json`).
    pub fn to_json(&self) -> Value {
        json!({
            "format": 1,
            "units": self.units,
            "routes": self.routes,
            "seeds": self.seeds,
            "seed": self.seed,
            "conditions": self.conditions.iter().map(|c| c.name()).collect::<Vec<_>>(),
            "floor_units": self.floor_units,
            "decisions_per_route": self.decisions_per_route,
            "eval_per_route": self.eval_per_route,
            "cue_encoding": self.cue_encoding.name(),
            "quick": self.quick,
            "in_degree": IN_DEGREE,
        })
    }

    /// The definition back from `sweep.json`.
    ///
    /// # Errors
    ///
    /// A message naming the field that is missing or wrong.
    pub fn from_json(v: &Value) -> Result<Sweep, String> {
        let field = |name: &str| v.get(name).ok_or(format!("sweep.json: no field {name}"));
        let usizes = |name: &str| -> Result<Vec<usize>, String> {
            field(name)?
                .as_array()
                .ok_or(format!("sweep.json: {name} is not a list"))?
                .iter()
                .map(|x| {
                    x.as_u64()
                        .map(|x| x as usize)
                        .ok_or(format!("sweep.json: {name}"))
                })
                .collect()
        };
        let u64_of = |name: &str| field(name)?.as_u64().ok_or(format!("sweep.json: {name}"));
        let conditions = field("conditions")?
            .as_array()
            .ok_or("sweep.json: conditions")?
            .iter()
            .map(|c| {
                let name = c.as_str().unwrap_or("");
                <Condition as clap::ValueEnum>::from_str(name, false)
                    .map_err(|_| format!("sweep.json: condition {name}"))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let cue = field("cue_encoding")?.as_str().unwrap_or("");
        let sweep = Sweep {
            units: usizes("units")?,
            routes: usizes("routes")?,
            seeds: u64_of("seeds")? as usize,
            seed: u64_of("seed")?,
            conditions,
            floor_units: field("floor_units")?.as_u64().map(|u| u as usize),
            decisions_per_route: u64_of("decisions_per_route")?,
            eval_per_route: u64_of("eval_per_route")? as usize,
            cue_encoding: <CueEncoding as clap::ValueEnum>::from_str(cue, false)
                .map_err(|_| format!("sweep.json: cue_encoding {cue}"))?,
            quick: field("quick")?.as_bool().ok_or("sweep.json: quick")?,
        };
        if sweep.to_json() != *v {
            return Err("sweep.json: unknown format or fields".into());
        }
        Ok(sweep)
    }

    /// FNV-1a hash of the canonical definition, as 16 hex digits.
    pub fn hash(&self) -> String {
        format!("{:016x}", fnv1a(self.to_json().to_string().as_bytes()))
    }

    /// The learning run of `trial`.
    ///
    /// # Errors
    ///
    /// A message if the derived settings do not validate.
    pub fn spec(&self, trial: &Trial) -> Result<RunSpec, String> {
        let decisions = self.decisions(trial.routes);
        let task = TaskConfig {
            cue_encoding: self.cue_encoding,
            ..TaskConfig::with_routes(trial.routes).map_err(|e| e.to_string())?
        };
        let mut agent = experiment::agent_config(decisions, self.stream_seed(trial));
        agent.reservoir.units = trial.units;
        agent.reservoir.density = (IN_DEGREE / trial.units as f64).min(1.0);
        agent.reservoir.inputs = task.observation_dim() + agent.actions.width();
        agent.reservoir = trial.condition.reservoir(&agent.reservoir);
        agent
            .validate()
            .map_err(|e| format!("trial {}: {e}", trial.index))?;
        Ok(RunSpec {
            condition: trial.condition,
            run: trial.seed,
            agent,
            task,
            decisions,
            eval_episodes: self.eval_per_route * trial.routes,
            record_figures: false,
        })
    }

    /// The seed of `trial`'s generator: a hash of (base seed + seed number, units, K,
    /// condition), so no two trials share a stream (and a 50- and a 400-unit reservoir
    /// do not share their first weights).
    pub fn stream_seed(&self, trial: &Trial) -> u64 {
        let mut bytes = Vec::with_capacity(40);
        bytes.extend_from_slice(&(self.seed + trial.seed as u64).to_le_bytes());
        bytes.extend_from_slice(&(trial.units as u64).to_le_bytes());
        bytes.extend_from_slice(&(trial.routes as u64).to_le_bytes());
        bytes.extend_from_slice(trial.condition.name().as_bytes());
        splitmix64(fnv1a(&bytes))
    }
}

/// 64-bit FNV-1a.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

/// The SplitMix64 finalizer: spreads a hash's bits over the whole word.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The shard from `--shard I/N`, else Slurm's array variables, else
/// `JOB_COMPLETION_INDEX` with `--shards N`; `None` means every trial in this process.
///
/// # Errors
///
/// A message naming the flag or variable that is malformed or out of range.
pub fn resolve_shard(
    shard: Option<&str>,
    shards: Option<usize>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<Option<Shard>, String> {
    let parse = |what: &str, v: &str| -> Result<usize, String> {
        v.trim()
            .parse::<usize>()
            .map_err(|_| format!("{what}: {v:?} is not a non-negative integer"))
    };
    let checked = |index: usize, count: usize, what: &str| {
        if count == 0 || index >= count {
            Err(format!("{what}: shard {index} of {count} (need 0 ≤ I < N)"))
        } else {
            Ok(Some(Shard { index, count }))
        }
    };
    if let Some(s) = shard {
        let (i, n) = s
            .split_once('/')
            .ok_or(format!("--shard: {s:?} is not I/N"))?;
        return checked(parse("--shard", i)?, parse("--shard", n)?, "--shard");
    }
    if let Some(id) = env("SLURM_ARRAY_TASK_ID") {
        let id = parse("SLURM_ARRAY_TASK_ID", &id)?;
        let count = env("SLURM_ARRAY_TASK_COUNT")
            .ok_or("SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not")?;
        let count = parse("SLURM_ARRAY_TASK_COUNT", &count)?;
        // Arrays may start at any index (--array=1-4): shards count from its minimum.
        let min = match env("SLURM_ARRAY_TASK_MIN") {
            Some(m) => parse("SLURM_ARRAY_TASK_MIN", &m)?,
            None => 0,
        };
        let index = id
            .checked_sub(min)
            .ok_or("SLURM_ARRAY_TASK_ID is below SLURM_ARRAY_TASK_MIN")?;
        return checked(index, count, "SLURM_ARRAY_TASK_ID");
    }
    if let Some(index) = env("JOB_COMPLETION_INDEX") {
        let index = parse("JOB_COMPLETION_INDEX", &index)?;
        let count = shards
            .ok_or("JOB_COMPLETION_INDEX is set: give the number of shards with --shards N")?;
        return checked(index, count, "JOB_COMPLETION_INDEX");
    }
    if shards.is_some() {
        return Err("--shards N needs JOB_COMPLETION_INDEX (or use --shard I/N)".into());
    }
    Ok(None)
}

/// One finished trial's line of `trials-<I>.jsonl`.
fn record(sweep: &Sweep, hash: &str, trial: &Trial, result: &experiment::RunResult) -> Value {
    let final_goals = crate::output::final_goals(result);
    json!({
        "sweep": hash,
        "trial": trial.index,
        "units": trial.units,
        "routes": trial.routes,
        "seed": trial.seed,
        "stream_seed": sweep.stream_seed(trial),
        "condition": trial.condition.name(),
        "greedy_success": result.greedy_success,
        "final_goals_per_2000": final_goals,
        "decisions": sweep.decisions(trial.routes),
        "wall_seconds": result.wall.as_secs_f64(),
        "refit_seconds": result.refit_time.as_secs_f64(),
        "episodes": result.episodes.len(),
    })
}

fn progress_bar(total: u64, done: u64, visible: bool) -> ProgressBar {
    let target = if visible {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    };
    let bar = ProgressBar::with_draw_target(Some(total), target);
    bar.set_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} trials  ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_position(done);
    bar.reset_eta();
    bar
}

/// Runs `sweep` (one shard of it, or all), appending to `trials-<I>.jsonl` in `out`;
/// without a shard, merges at the end. Returns what to print.
///
/// # Errors
///
/// A message naming the bad flag, file or trial.
pub fn execute(args: &SweepArgs) -> Result<String, String> {
    let env = |name: &str| std::env::var(name).ok();
    execute_with_env(args, &env)
}

/// [`execute`] with the environment given (tests).
pub fn execute_with_env(
    args: &SweepArgs,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<String, String> {
    let sweep = Sweep::from_args(args)?;
    let shard = resolve_shard(args.shard.as_deref(), args.shards, env)?;
    let threads = crate::checked_threads(args.threads)?;
    let trials = sweep.trials();
    let specs = trials
        .iter()
        .map(|t| sweep.spec(t))
        .collect::<Result<Vec<_>, _>>()?;
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|e| format!("creating {}: {e}", out.display()))?;
    store::write_definition(out, &sweep)?;
    let hash = sweep.hash();
    let Shard { index, count } = shard.unwrap_or(Shard { index: 0, count: 1 });
    let path = store::shard_path(out, index);
    let (mut done, note) = store::load_and_repair(&path, &hash)?;
    done.extend(store::recorded_elsewhere(out, &path, &hash)?);
    if let Some(note) = &note {
        eprintln!("{note}");
    }
    let mine: Vec<usize> = trials
        .iter()
        .filter(|t| t.index % count == index)
        .map(|t| t.index)
        .collect();
    let todo: Vec<usize> = mine.iter().copied().filter(|i| !done.contains(i)).collect();
    let visible = !args.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr());
    let bar = progress_bar(mine.len() as u64, (mine.len() - todo.len()) as u64, visible);
    let writer = Mutex::new(store::Appender::open(&path)?);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| format!("--threads {threads}: cannot start the worker threads: {e}"))?;
    let started = std::time::Instant::now();
    pool.install(|| {
        todo.par_iter().try_for_each(|&i| {
            let result =
                experiment::run(&specs[i], &|_| {}).map_err(|e| format!("trial {i}: {e}"))?;
            let line = record(&sweep, &hash, &trials[i], &result);
            writer
                .lock()
                .map_err(|_| "a worker panicked".to_string())?
                .append(&line)?;
            bar.inc(1);
            Ok::<(), String>(())
        })
    })?;
    bar.finish_and_clear();
    let mut report = format!(
        "shard {index}/{count}: {} trials run, {} already recorded (in any shard file), {:.1} s, in {}",
        todo.len(),
        mine.len() - todo.len(),
        started.elapsed().as_secs_f64(),
        path.display()
    );
    if shard.is_none() {
        report.push('\n');
        report.push_str(&crate::capacity::merge(out, false)?);
    } else {
        report.push_str(&format!(
            "\nwhen every shard has finished: cargo run --release --example tmaze_epuck -- merge --out {}",
            out.display()
        ));
    }
    Ok(report)
}

/// The path of `out`'s merged trial file.
pub fn merged_path(out: &Path) -> PathBuf {
    out.join("trials.jsonl")
}

#[cfg(test)]
mod tests;
