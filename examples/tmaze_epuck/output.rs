//! The files the experiment writes (CSV, JSON) and the statistics behind them.

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::Path;

use serde_json::json;

use crate::arena::Side;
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
/// `[left, right]`.
pub fn final_goals(result: &RunResult) -> [f64; 2] {
    let bins = result.goals.len();
    let last = ((FINAL_DECISIONS / BIN) as usize).clamp(1, bins.max(1));
    let tail = &result.goals[bins.saturating_sub(last)..];
    [0, 1].map(|c| tail.iter().map(|g| f64::from(g[c])).sum::<f64>() / tail.len().max(1) as f64)
}

fn side_name(side: Side) -> &'static str {
    match side {
        Side::Left => "left",
        Side::Right => "right",
    }
}

/// `goals.csv`: condition, run, bin start, cue, goals.
pub fn write_goals(path: &Path, results: &[RunResult]) -> io::Result<()> {
    let mut out = io::BufWriter::new(std::fs::File::create(path)?);
    writeln!(out, "condition,run,bin_start,cue,goals")?;
    for r in results {
        for (b, g) in r.goals.iter().enumerate() {
            for (c, side) in [Side::Left, Side::Right].into_iter().enumerate() {
                writeln!(
                    out,
                    "{},{},{},{},{}",
                    r.condition.name(),
                    r.run,
                    b as u64 * BIN,
                    side_name(side),
                    g[c]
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
        for e in &r.episodes {
            writeln!(
                out,
                "{},{},{},{},{},{},{}",
                r.condition.name(),
                r.run,
                e.start_decision,
                side_name(e.cue),
                e.outcome.name(),
                e.length,
                e.passing_side.map_or("none", side_name)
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
    pub greedy: [(f64, f64); 2],
    /// Final goals per 2 000 per cue: (mean, std) over runs.
    pub final_goals: [(f64, f64); 2],
    /// Mean wall time per run, s.
    pub wall_per_run: f64,
    pub greedy_per_run: Vec<[f64; 2]>,
    /// Per run: seed, wall time and time spent refitting, s.
    pub timing_per_run: Vec<(u64, f64, f64)>,
}

pub fn condition_stats(conditions: &[Condition], results: &[RunResult]) -> Vec<ConditionStats> {
    conditions
        .iter()
        .map(|&condition| {
            let rs: Vec<&RunResult> = results
                .iter()
                .filter(|r| r.condition == condition)
                .collect();
            let per_cue = |f: &dyn Fn(&RunResult) -> [f64; 2]| {
                [0, 1].map(|c| mean_std(&rs.iter().map(|r| f(r)[c]).collect::<Vec<_>>()))
            };
            ConditionStats {
                condition,
                runs: rs.len(),
                greedy: per_cue(&|r| r.greedy_success),
                final_goals: per_cue(&final_goals),
                wall_per_run: rs.iter().map(|r| r.wall.as_secs_f64()).sum::<f64>()
                    / rs.len() as f64,
                greedy_per_run: rs.iter().map(|r| r.greedy_success).collect(),
                timing_per_run: rs.iter().map(|r| (r.seed, r.wall.as_secs_f64(), r.refit_time.as_secs_f64())).collect(),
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
        conditions.insert(
            s.condition.name().to_string(),
            json!({
                "runs": s.runs,
                "greedy_success": {"left": s.greedy[0].0, "right": s.greedy[1].0},
                "greedy_success_std": {"left": s.greedy[0].1, "right": s.greedy[1].1},
                "greedy_success_per_run": s.greedy_per_run.iter().map(|g| json!({"left": g[0], "right": g[1]})).collect::<Vec<_>>(),
                "final_goals_per_2000": {"left": pair(s.final_goals[0]), "right": pair(s.final_goals[1])},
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

/// The table printed at the end of a run.
pub fn table(stats: &[ConditionStats], wall_seconds: f64) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| condition | runs | greedy success left | greedy success right | final goals/2000 left | final goals/2000 right | s per run |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|");
    for s in stats {
        let pct = |v: (f64, f64)| format!("{:.1} ± {:.1} %", 100.0 * v.0, 100.0 * v.1);
        let goals = |v: (f64, f64)| format!("{:.1} ± {:.1}", v.0, v.1);
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {:.1} |",
            s.condition.name(),
            s.runs,
            pct(s.greedy[0]),
            pct(s.greedy[1]),
            goals(s.final_goals[0]),
            goals(s.final_goals[1]),
            s.wall_per_run
        );
    }
    let _ = writeln!(t, "\nwall time {wall_seconds:.1} s");
    t
}
