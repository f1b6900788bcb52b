//! The files the experiment writes (CSV, JSON) and the statistics behind them.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use serde_json::json;

use crate::arena::Side;
use crate::experiment::final_phase_success;
use crate::experiment::{BIN, Condition, RunResult};

/// Mean and (population) standard deviation.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

/// Decisions at the end of a run over which "final" goal rates are averaged.
pub const FINAL_DECISIONS: u64 = 20_000;

/// Mean goals per bin over the last [`FINAL_DECISIONS`] (fewer if the run is shorter),
/// per cue (K = 2: `[left, right]`).
pub fn final_goals(result: &RunResult) -> Vec<f64> {
    let bins = result.goals.len();
    let last = ((FINAL_DECISIONS / BIN) as usize).clamp(1, bins.max(1));
    let tail = &result.goals[bins.saturating_sub(last)..];
    (0..result.greedy_success.len())
        .map(|c| tail.iter().map(|g| f64::from(g[c])).sum::<f64>() / tail.len().max(1) as f64)
        .collect()
}

/// The name of route `route` of `routes`: `left` / `right` for the paper's two, else
/// `route0`, `route1`, … (route 0 is the easternmost).
pub fn route_name(route: usize, routes: usize) -> String {
    match Side::from_route(route).filter(|_| routes == 2) {
        Some(side) => side.name().to_string(),
        None => format!("route{route}"),
    }
}

/// `goals.csv`: condition, run, bin start, cue, goals.
pub fn write_goals(path: &Path, results: &[RunResult]) -> io::Result<()> {
    let mut out = io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "condition,run,bin_start,cue,goals")?;
    for r in results {
        for (b, g) in r.goals.iter().enumerate() {
            for (c, goals) in g.iter().enumerate() {
                writeln!(
                    out,
                    "{},{},{},{},{}",
                    r.condition.name(),
                    r.run,
                    b as u64 * BIN,
                    route_name(c, g.len()),
                    goals
                )?;
            }
        }
    }
    out.flush()
}

/// `episodes.csv`: one row per training episode.
pub fn write_episodes(path: &Path, results: &[RunResult]) -> io::Result<()> {
    let mut out = io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(
        out,
        "condition,run,start_decision,cue,outcome,length,passing_side"
    )?;
    for r in results {
        let routes = r.greedy_success.len();
        let name = |route: usize| route_name(route, routes);
        for e in &r.episodes {
            writeln!(
                out,
                "{},{},{},{},{},{},{}",
                r.condition.name(),
                r.run,
                e.start_decision,
                name(e.cue),
                e.outcome.name(),
                e.length,
                e.passing_side.map_or("none".to_string(), name)
            )?;
        }
    }
    out.flush()
}

/// Per-condition aggregates used by the summary, the table and the README.
#[derive(Debug, Clone)]
pub struct ConditionStats {
    pub condition: Condition,
    pub runs: usize,
    /// Greedy success per cue: (mean, std) over runs.
    pub greedy: Vec<(f64, f64)>,
    /// Final goals per 2 000 per cue: (mean, std) over runs.
    pub final_goals: Vec<(f64, f64)>,
    /// Success per cue during the last ε phase (ε = 0.01), all runs' episodes pooled.
    pub final_phase_success: Vec<f64>,
    /// Share of the final goals that went to each run's preferred cue: (mean, std) over
    /// runs; 0.5 is balanced, 1 is one side only.
    pub preferred_share: (f64, f64),
    /// Mean wall time per run, s.
    pub wall_per_run: f64,
    pub greedy_per_run: Vec<Vec<f64>>,
    /// Per run: seed, wall time and time spent refitting, s.
    pub timing_per_run: Vec<(u64, f64, f64)>,
}

/// Aggregates of `results` per condition; `last_phase` is the decision at which the
/// last ε phase starts.
pub fn condition_stats(
    conditions: &[Condition],
    results: &[RunResult],
    last_phase: u64,
) -> Vec<ConditionStats> {
    conditions
        .iter()
        .map(|&condition| {
            let rs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.condition == condition)
                .collect();
            let routes = rs.first().map_or(0, |r| r.greedy_success.len());
            let per_cue = |f: &dyn Fn(&RunResult) -> Vec<f64>| {
                (0..routes)
                    .map(|c| mean_std(&rs.iter().map(|r| f(r)[c]).collect::<Vec<_>>()))
                    .collect::<Vec<_>>()
            };
            let pooled: Vec<_> = rs.iter().flat_map(|r| r.episodes.iter().copied()).collect();
            ConditionStats {
                condition,
                runs: rs.len(),
                greedy: per_cue(&|r| r.greedy_success.clone()),
                final_goals: per_cue(&final_goals),
                final_phase_success: final_phase_success(&pooled, routes, last_phase),
                preferred_share: mean_std(
                    &rs.iter()
                        .map(|r| {
                            let g = final_goals(r);
                            let total: f64 = g.iter().sum();
                            if total > 0.0 {
                                g.iter().copied().fold(0.0, f64::max) / total
                            } else {
                                1.0 / g.len() as f64
                            }
                        })
                        .collect::<Vec<_>>(),
                ),
                wall_per_run: rs.iter().map(|r| r.wall.as_secs_f64()).sum::<f64>()
                    / rs.len() as f64,
                greedy_per_run: rs.iter().map(|r| r.greedy_success.clone()).collect(),
                timing_per_run: rs
                    .iter()
                    .map(|r| (r.seed, r.wall.as_secs_f64(), r.refit_time.as_secs_f64()))
                    .collect(),
            }
        })
        .collect()
}

/// `summary.json`.
pub fn write_summary(
    path: &Path,
    decisions: u64,
    runs: usize,
    wall_seconds: f64,
    settings: serde_json::Value,
    stats: &[ConditionStats],
) -> io::Result<()> {
    let mut conditions = serde_json::Map::new();
    for s in stats {
        let pair = |v: (f64, f64)| json!({"mean": v.0, "std": v.1});
        let by_route = |values: &mut dyn Iterator<Item = serde_json::Value>| {
            let mut m = serde_json::Map::new();
            for (r, v) in values.enumerate() {
                m.insert(route_name(r, s.greedy.len()), v);
            }
            serde_json::Value::Object(m)
        };
        conditions.insert(
            s.condition.name().to_string(),
            json!({
                "runs": s.runs,
                "greedy_success": by_route(&mut s.greedy.iter().map(|g| json!(g.0))),
                "greedy_success_std": by_route(&mut s.greedy.iter().map(|g| json!(g.1))),
                "greedy_success_per_run": s.greedy_per_run.iter().map(|g| by_route(&mut g.iter().map(|v| json!(v)))).collect::<Vec<_>>(),
                "final_goals_per_2000": by_route(&mut s.final_goals.iter().map(|&g| pair(g))),
                "success_in_last_epsilon_phase": by_route(&mut s.final_phase_success.iter().map(|v| json!(v))),
                "preferred_cue_share_of_final_goals": pair(s.preferred_share),
                "wall_seconds_per_run": s.wall_per_run,
                "runs_detail": s.timing_per_run.iter().map(|&(seed, wall, refit)| json!({"seed": seed, "wall_seconds": wall, "refit_seconds": refit})).collect::<Vec<_>>(),
            }),
        );
    }
    let summary = json!({
        "decisions": decisions,
        "runs": runs,
        "wall_seconds": wall_seconds,
        "settings": settings,
        "conditions": conditions,
    });
    std::fs::write(
        path,
        serde_json::to_string_pretty(&summary).expect("JSON") + "\n",
    )
}

/// The table printed at the end of a run (one greedy and one final-goals column per
/// route).
pub fn table(stats: &[ConditionStats], wall_seconds: f64) -> String {
    let mut t = String::new();
    let routes = stats.first().map_or(2, |s| s.greedy.len());
    let names: Vec<String> = (0..routes).map(|r| route_name(r, routes)).collect();
    let mut header = String::from("| condition | runs |");
    for n in &names {
        let _ = write!(header, " greedy success {n} |");
    }
    for n in &names {
        let _ = write!(header, " final goals/2000 {n} |");
    }
    let _ = writeln!(t, "{header} preferred-cue share | s per run |");
    let _ = writeln!(t, "|---|---|{}---|---|", "---|".repeat(2 * routes));
    for s in stats {
        let pct = |v: (f64, f64)| format!("{:.1} ± {:.1} %", 100.0 * v.0, 100.0 * v.1);
        let goals = |v: (f64, f64)| format!("{:.1} ± {:.1}", v.0, v.1);
        let mut row = format!("| {} | {} |", s.condition.name(), s.runs);
        for &g in &s.greedy {
            let _ = write!(row, " {} |", pct(g));
        }
        for &g in &s.final_goals {
            let _ = write!(row, " {} |", goals(g));
        }
        let _ = writeln!(
            t,
            "{row} {} | {:.1} |",
            pct(s.preferred_share),
            s.wall_per_run
        );
    }
    let _ = writeln!(t, "\nwall time {wall_seconds:.1} s");
    t
}
