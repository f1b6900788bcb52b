//! `merge`: the shards' trials checked and combined into `trials.jsonl`, the capacity
//! per reservoir size (`capacity.json`) and its figures.
//!
//! Capacity of a size: the largest K whose mean greedy success (over seeds, of each
//! trial's mean over routes) is ≥ 0.90 with every route's mean ≥ 0.80; 1 if no K in the
//! sweep passes (one route needs no memory).

use std::fmt::Write as _;
use std::path::Path;

use serde_json::{Value, json};

use crate::experiment::Condition;
use crate::output::mean_std;
use crate::store;
use crate::sweep::{Sweep, merged_path};

/// Mean greedy success a K must reach.
pub const MEAN_THRESHOLD: f64 = 0.90;
/// Greedy success every route of a K must reach (mean over seeds).
pub const ROUTE_THRESHOLD: f64 = 0.80;

/// One (condition, size, K) cell of the sweep.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    pub routes: usize,
    /// Mean and std over seeds of the per-trial mean success over routes.
    pub mean: f64,
    pub std: f64,
    /// Per route, the mean success over seeds.
    pub route_means: Vec<f64>,
    pub seeds: usize,
}

impl Cell {
    /// Whether this K counts as held.
    pub fn passes(&self) -> bool {
        self.mean >= MEAN_THRESHOLD && self.route_means.iter().all(|&r| r >= ROUTE_THRESHOLD)
    }
}

/// One (condition, size) row: its cells by K and its capacity.
#[derive(Debug, Clone, PartialEq)]
pub struct SizeRow {
    pub condition: Condition,
    pub units: usize,
    pub cells: Vec<Cell>,
    pub capacity: usize,
}

/// The rows of `records` (complete, in trial order) for `sweep`.
pub fn rows(sweep: &Sweep, records: &[Value]) -> Vec<SizeRow> {
    let mut groups: Vec<(Condition, usize)> = Vec::new();
    for t in sweep.trials() {
        if !groups.contains(&(t.condition, t.units)) {
            groups.push((t.condition, t.units));
        }
    }
    groups
        .into_iter()
        .map(|(condition, units)| {
            let cells: Vec<Cell> = sweep
                .routes
                .iter()
                .map(|&k| {
                    let per_trial: Vec<Vec<f64>> = records
                        .iter()
                        .filter(|r| {
                            r["condition"] == condition.name()
                                && r["units"] == units
                                && r["routes"] == k
                        })
                        .map(|r| {
                            r["greedy_success"]
                                .as_array()
                                .map(|a| a.iter().filter_map(Value::as_f64).collect())
                                .unwrap_or_default()
                        })
                        .collect();
                    let means: Vec<f64> = per_trial.iter().map(|s| mean_std(s).0).collect();
                    let (mean, std) = mean_std(&means);
                    let route_means = (0..k)
                        .map(|r| mean_std(&per_trial.iter().map(|s| s[r]).collect::<Vec<_>>()).0)
                        .collect();
                    Cell {
                        routes: k,
                        mean,
                        std,
                        route_means,
                        seeds: per_trial.len(),
                    }
                })
                .collect();
            let capacity = cells
                .iter()
                .filter(|c| c.passes())
                .map(|c| c.routes)
                .max()
                .unwrap_or(1);
            SizeRow {
                condition,
                units,
                cells,
                capacity,
            }
        })
        .collect()
}

/// Checks that `records` are exactly the trials of `sweep` (or, with `allow_incomplete`,
/// some of them), with matching parameters; returns the missing trial indices.
fn check_complete(
    sweep: &Sweep,
    records: &std::collections::BTreeMap<usize, Value>,
    allow_incomplete: bool,
) -> Result<Vec<usize>, String> {
    let trials = sweep.trials();
    let missing: Vec<usize> = trials
        .iter()
        .map(|t| t.index)
        .filter(|i| !records.contains_key(i))
        .collect();
    if !missing.is_empty() && !allow_incomplete {
        let shown: Vec<String> = missing.iter().take(10).map(usize::to_string).collect();
        return Err(format!(
            "{} of {} trials are missing (e.g. {}): run the shards that hold them first",
            missing.len(),
            trials.len(),
            shown.join(", ")
        ));
    }
    if let Some(&extra) = records.keys().find(|&&i| i >= trials.len()) {
        return Err(format!(
            "trial {extra} is not part of this sweep ({} trials)",
            trials.len()
        ));
    }
    for t in trials.iter().filter(|t| records.contains_key(&t.index)) {
        let r = &records[&t.index];
        let expected = (
            t.units,
            t.routes,
            t.seed,
            t.condition.name(),
            sweep.stream_seed(t),
        );
        let found = (
            r["units"].as_u64().map(|v| v as usize),
            r["routes"].as_u64().map(|v| v as usize),
            r["seed"].as_u64().map(|v| v as usize),
            r["condition"].as_str(),
            r["stream_seed"].as_u64(),
        );
        let routes_ok = r["greedy_success"]
            .as_array()
            .is_some_and(|a| a.len() == t.routes);
        if found
            != (
                Some(expected.0),
                Some(expected.1),
                Some(expected.2),
                Some(expected.3),
                Some(expected.4),
            )
            || !routes_ok
        {
            return Err(format!(
                "trial {}: recorded parameters {found:?} differ from the definition's {expected:?}",
                t.index
            ));
        }
    }
    Ok(missing)
}

fn cell_json(c: &Cell) -> Value {
    json!({
        "routes": c.routes,
        "mean_greedy_success": c.mean,
        "std_greedy_success": c.std,
        "route_means": c.route_means,
        "seeds": c.seeds,
        "holds": c.passes(),
    })
}

/// The text table of one condition's rows: mean ± std success per size × K, and the
/// capacity.
pub fn table(rows: &[SizeRow], routes: &[usize]) -> String {
    let mut t = String::new();
    let mut header = String::from("| condition | units |");
    for k in routes {
        let _ = write!(header, " K = {k} |");
    }
    let _ = writeln!(t, "{header} capacity |");
    let _ = writeln!(t, "|---|---|{}---|", "---|".repeat(routes.len()));
    for r in rows {
        let mut line = format!("| {} | {} |", r.condition.name(), r.units);
        for c in &r.cells {
            let worst = c.route_means.iter().copied().fold(f64::INFINITY, f64::min);
            let _ = write!(
                line,
                " {:.0} ± {:.0} % (worst route {:.0} %) |",
                100.0 * c.mean,
                100.0 * c.std,
                100.0 * worst
            );
        }
        let _ = writeln!(t, "{line} {} |", r.capacity);
    }
    t
}

/// A merged directory's results without their timing: the `trials.jsonl` records and
/// `capacity.json` (what two runs of one sweep must share, however they were sharded).
///
/// # Errors
///
/// A message naming the file that is missing or malformed.
pub fn comparable(out: &Path) -> Result<(Vec<Value>, Value), String> {
    let read = |name: &str| {
        let path = out.join(name);
        std::fs::read_to_string(&path).map_err(|e| format!("reading {}: {e}", path.display()))
    };
    let trials = read("trials.jsonl")?
        .lines()
        .map(|l| serde_json::from_str(l).map(|v| store::without_timing(&v)))
        .collect::<Result<Vec<Value>, _>>()
        .map_err(|e| format!("{}: {e}", out.join("trials.jsonl").display()))?;
    let mut capacity: Value = serde_json::from_str(&read("capacity.json")?)
        .map_err(|e| format!("{}: {e}", out.join("capacity.json").display()))?;
    if let Some(m) = capacity.as_object_mut() {
        m.remove("timing");
    }
    Ok((trials, capacity))
}

/// `merge`, then (with `same_as`) the check that the results equal another directory's.
///
/// # Errors
///
/// As [`merge`], or a message saying where the two differ.
pub fn merge_command(args: &crate::sweep::MergeArgs) -> Result<String, String> {
    let report = merge(&args.out, args.allow_incomplete)?;
    let Some(other) = &args.same_as else {
        return Ok(report);
    };
    let (a, b) = (comparable(&args.out)?, comparable(other)?);
    if a.1 != b.1 {
        return Err(format!(
            "capacity.json differs between {} and {}",
            args.out.display(),
            other.display()
        ));
    }
    if let Some(i) = (0..a.0.len().max(b.0.len())).find(|&i| a.0.get(i) != b.0.get(i)) {
        return Err(format!(
            "trials.jsonl differs between {} and {} at line {}",
            args.out.display(),
            other.display(),
            i + 1
        ));
    }
    Ok(format!(
        "{report}
same results as {} ({} trials, capacity.json equal)",
        other.display(),
        a.0.len()
    ))
}

/// Merges the shard files in `out`: checks, writes `trials.jsonl`, `capacity.json`,
/// `capacity.svg` and `capacity_heatmap.svg`; returns the table. With
/// `allow_incomplete`, missing trials are listed instead of refused.
///
/// # Errors
///
/// A message naming the file, line or trial that is missing or inconsistent.
pub fn merge(out: &Path, allow_incomplete: bool) -> Result<String, String> {
    let sweep = store::read_definition(out)?;
    let hash = sweep.hash();
    let records = store::read_all(out, &hash)?;
    let missing = check_complete(&sweep, &records, allow_incomplete)?;
    let total_trials = sweep.trials().len();
    let ordered: Vec<Value> = records.into_values().collect();
    let mut text = String::new();
    for r in &ordered {
        text.push_str(&r.to_string());
        text.push('\n');
    }
    let trials_path = merged_path(out);
    std::fs::write(&trials_path, text)
        .map_err(|e| format!("writing {}: {e}", trials_path.display()))?;
    let rows = rows(&sweep, &ordered);
    let walls: Vec<(f64, &Value)> = ordered
        .iter()
        .map(|r| (r["wall_seconds"].as_f64().unwrap_or(0.0), r))
        .collect();
    let total: f64 = walls.iter().map(|w| w.0).sum();
    let largest = walls
        .iter()
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|&(s, r)| json!({"wall_seconds": s, "trial": r["trial"], "units": r["units"], "routes": r["routes"], "condition": r["condition"]}));
    let capacity = json!({
        "sweep": hash,
        "definition": sweep.to_json(),
        "criterion": {
            "mean_greedy_success_at_least": MEAN_THRESHOLD,
            "every_route_at_least": ROUTE_THRESHOLD,
            "capacity_if_no_k_holds": 1,
        },
        "sizes": rows.iter().map(|r| json!({
            "condition": r.condition.name(),
            "units": r.units,
            "capacity": r.capacity,
            "per_k": r.cells.iter().map(cell_json).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "timing": {"trial_seconds_total": total, "largest_trial": largest},
    });
    let mut capacity = capacity;
    if !missing.is_empty() {
        capacity["complete"] = json!(false);
        capacity["missing_trials"] = json!(missing);
    }
    let path = out.join("capacity.json");
    std::fs::write(
        &path,
        serde_json::to_string_pretty(&capacity).expect("JSON") + "\n",
    )
    .map_err(|e| format!("writing {}: {e}", path.display()))?;
    let title_note = match (sweep.quick, missing.is_empty()) {
        (true, _) => " (smoke test)".to_string(),
        (false, true) => String::new(),
        (false, false) => format!(
            " (partial: {} of {total_trials} trials)",
            total_trials - missing.len()
        ),
    };
    let title_note = title_note.as_str();
    crate::capacity_plots::curve(&out.join("capacity.svg"), &rows, &sweep, title_note)
        .map_err(|e| format!("capacity.svg: {e}"))?;
    crate::capacity_plots::heatmap(&out.join("capacity_heatmap.svg"), &rows, &sweep, title_note)
        .map_err(|e| format!("capacity_heatmap.svg: {e}"))?;
    Ok(format!(
        "{}\n{} trials merged ({:.1} trial-seconds; largest {}) into {}",
        table(&rows, &sweep.routes),
        ordered.len(),
        total,
        capacity["timing"]["largest_trial"],
        out.display()
    ))
}
