//! The paper's figures as SVG: Fig. 5 (goals per 2 000 decisions), Fig. 6(a) (robot
//! paths at stages of learning) and Fig. 6(b/c) (principal components of reservoir
//! states).

use std::path::Path;

use faer::Mat;
use plotters::prelude::*;

use crate::arena::{Arena, Rect};
use crate::experiment::{BIN, Condition, RunResult, STAGES, StateTrace};
use crate::output::mean_std;
use crate::task::Outcome;

type PlotResult = Result<(), Box<dyn std::error::Error>>;

const LEFT_COLOUR: RGBColor = RGBColor(20, 20, 20);
const RIGHT_COLOUR: RGBColor = RGBColor(30, 90, 220);

/// Colours of routes 2, 3, … (routes 0 and 1 keep the paper figure's black and blue).
const MORE_COLOURS: [RGBColor; 6] = [
    RGBColor(210, 60, 40),
    RGBColor(40, 160, 60),
    RGBColor(200, 130, 0),
    RGBColor(140, 60, 180),
    RGBColor(0, 150, 150),
    RGBColor(120, 120, 120),
];

/// The colour of cue (route) `route`.
pub fn cue_colour(route: usize) -> RGBColor {
    match route {
        0 => LEFT_COLOUR,
        1 => RIGHT_COLOUR,
        r => MORE_COLOURS[(r - 2) % MORE_COLOURS.len()],
    }
}

/// One line of a goals panel: its label, colour, and the goals of a run in a bin.
type GoalSeries<'a> = (&'static str, RGBColor, &'a dyn Fn(&RunResult, usize) -> f64);

/// Fig. 5: mean ± std over runs of goals per bin, left and right cue, one panel per
/// condition (the paper's panels); then, for each control condition, a panel split by
/// each run's *preferred* cue instead — a memoryless agent masters one side, but which
/// side differs from run to run, so the per-cue means of (b) hide it.
pub fn fig5(path: &Path, conditions: &[Condition], results: &[RunResult]) -> PlotResult {
    let controls: Vec<Condition> = conditions
        .iter()
        .copied()
        .filter(|&c| c != Condition::Esn)
        .collect();
    let panel_count = conditions.len() + controls.len();
    let root = SVGBackend::new(path, (900, 300 * panel_count as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((panel_count, 1));
    let y_max = results
        .iter()
        .flat_map(|r| r.goals.iter().flat_map(|g| g.iter()))
        .copied()
        .max()
        .unwrap_or(1)
        .max(1);
    let by_cue = |cue: usize| move |r: &RunResult, b: usize| f64::from(r.goals[b][cue]);
    let (left, right) = (by_cue(0), by_cue(1));
    let preferred = |r: &RunResult, b: usize| f64::from(r.goals[b][preferred_cue(r)]);
    let other = |r: &RunResult, b: usize| f64::from(r.goals[b][1 - preferred_cue(r)]);
    let mut letters = (b'a'..).map(char::from);
    for (panel, &condition) in panels.iter().zip(conditions) {
        let title = format!(
            "({}) {} — goals per {BIN} decisions by cue",
            letters.next().unwrap_or('?'),
            condition.name()
        );
        let series: [GoalSeries; 2] = [
            ("left cue", LEFT_COLOUR, &left),
            ("right cue", RIGHT_COLOUR, &right),
        ];
        goals_panel(panel, &title, condition, results, y_max, &series)?;
    }
    for (panel, &condition) in panels[conditions.len()..].iter().zip(&controls) {
        let title = format!(
            "({}) {} — by each run's preferred cue (most goals in its last 20k decisions)",
            letters.next().unwrap_or('?'),
            condition.name()
        );
        let series: [GoalSeries; 2] = [
            ("preferred cue", RGBColor(200, 60, 30), &preferred),
            ("other cue", RGBColor(120, 120, 120), &other),
        ];
        goals_panel(panel, &title, condition, results, y_max, &series)?;
    }
    root.present()?;
    Ok(())
}

/// The cue (K = 2: 0 = left, 1 = right) with the most goals at the end of the run (the
/// first of equals).
pub fn preferred_cue(r: &RunResult) -> usize {
    let goals = crate::output::final_goals(r);
    let mut best = 0;
    for (c, &g) in goals.iter().enumerate() {
        if g > goals[best] {
            best = c;
        }
    }
    best
}

fn goals_panel<DB: DrawingBackend>(
    panel: &DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    condition: Condition,
    results: &[RunResult],
    y_max: u32,
    series: &[GoalSeries],
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let runs: Vec<&RunResult> = results
        .iter()
        .filter(|r| r.condition == condition)
        .collect();
    let bins = runs.iter().map(|r| r.goals.len()).min().unwrap_or(0);
    let x_max = bins as f64 * BIN as f64;
    let mut chart = ChartBuilder::on(panel)
        .caption(
            format!("{title}, mean ± std over {} runs", runs.len()),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..x_max.max(1.0), 0.0..(f64::from(y_max) * 1.1))?;
    chart
        .configure_mesh()
        .x_desc("decisions")
        .y_desc("goals")
        .x_label_formatter(&|x| format!("{}k", (x / 1000.0).round()))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    for &(label, colour, goals) in series {
        let stats: Vec<(f64, f64, f64)> = (0..bins)
            .map(|b| {
                let v: Vec<f64> = runs.iter().map(|r| goals(r, b)).collect();
                let (m, s) = mean_std(&v);
                ((b as f64 + 0.5) * BIN as f64, m, s)
            })
            .collect();
        let band: Vec<(f64, f64)> = stats
            .iter()
            .map(|&(x, m, s)| (x, m + s))
            .chain(stats.iter().rev().map(|&(x, m, s)| (x, (m - s).max(0.0))))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            colour.mix(0.18).filled(),
        )))?;
        chart
            .draw_series(LineSeries::new(
                stats.iter().map(|&(x, m, _)| (x, m)),
                colour.stroke_width(2),
            ))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn draw_rect<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    r: &Rect,
    style: ShapeStyle,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    chart.draw_series(std::iter::once(Rectangle::new(
        [(r.x_min, r.y_min), (r.x_max, r.y_max)],
        style,
    )))?;
    Ok(())
}

/// Fig. 6(a): robot paths in the arena at stages of learning (columns), one row per
/// condition, coloured by cue.
pub fn fig6_trajectories(
    path: &Path,
    arena: &Arena,
    conditions: &[Condition],
    results: &[RunResult],
    decisions: u64,
) -> PlotResult {
    let rows = conditions.len();
    let root =
        SVGBackend::new(path, (260 * STAGES.len() as u32, 330 * rows as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((rows, STAGES.len()));
    let a = arena.interior;
    for (row, &condition) in conditions.iter().enumerate() {
        let Some(result) = results
            .iter()
            .find(|r| r.condition == condition && !r.trajectories.is_empty())
        else {
            continue;
        };
        for (stage, fraction) in STAGES.iter().enumerate() {
            let panel = &panels[row * STAGES.len() + stage];
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{} run {} from decision {}",
                        condition.name(),
                        result.run,
                        (fraction * decisions as f64) as u64
                    ),
                    ("sans-serif", 13),
                )
                .margin(6)
                .build_cartesian_2d(a.x_min - 2.0..a.x_max + 2.0, a.y_min - 2.0..a.y_max + 2.0)?;
            draw_rect(&mut chart, &a, BLACK.stroke_width(2))?;
            for obstacle in &arena.obstacles {
                draw_rect(&mut chart, obstacle, BLACK.mix(0.6).filled())?;
            }
            draw_rect(
                &mut chart,
                &arena.goal,
                RGBColor(120, 200, 230).mix(0.35).filled(),
            )?;
            draw_rect(&mut chart, &arena.start, BLACK.stroke_width(1))?;
            for t in result.trajectories.iter().filter(|t| t.stage == stage) {
                let colour = cue_colour(t.cue);
                chart.draw_series(LineSeries::new(
                    t.path.iter().map(|p| (p.x, p.y)),
                    colour.stroke_width(1),
                ))?;
                // Success ends in a dot, a crash in a cross, a time-out in a ring.
                if let Some(end) = t.path.last() {
                    let at = (end.x, end.y);
                    match t.outcome {
                        Outcome::Success => chart.draw_series(std::iter::once(Circle::new(
                            at,
                            3,
                            colour.filled(),
                        )))?,
                        Outcome::Collision => chart.draw_series(std::iter::once(Cross::new(
                            at,
                            4,
                            colour.stroke_width(2),
                        )))?,
                        Outcome::Timeout | Outcome::WrongSide => chart.draw_series(
                            std::iter::once(Circle::new(at, 4, colour.stroke_width(1))),
                        )?,
                    };
                }
            }
        }
    }
    root.present()?;
    Ok(())
}

/// The first three principal components of the rows of `trace.states` (through faer's
/// symmetric eigendecomposition of the covariance), one `[pc1, pc2, pc3]` per row, and the
/// fraction of variance each explains.
pub fn principal_components(trace: &StateTrace) -> (Vec<[f64; 3]>, [f64; 3]) {
    let n = trace.units;
    let rows = trace.states.len() / n;
    let mean: Vec<f64> = (0..n)
        .map(|j| (0..rows).map(|i| trace.states[i * n + j]).sum::<f64>() / rows as f64)
        .collect();
    let x = Mat::<f64>::from_fn(rows, n, |i, j| trace.states[i * n + j] - mean[j]);
    let cov = x.transpose() * &x;
    let eig = cov
        .self_adjoint_eigen(faer::Side::Lower)
        .expect("symmetric eigendecomposition");
    let (u, s) = (eig.U(), eig.S());
    let total: f64 = (0..n).map(|k| s[k].max(0.0)).sum();
    let top = [n - 1, n - 2, n - 3];
    let explained = top.map(|k| s[k].max(0.0) / total);
    let pcs = (0..rows)
        .map(|i| top.map(|k| (0..n).map(|j| x[(i, j)] * u[(j, k)]).sum()))
        .collect();
    (pcs, explained)
}

/// Fig. 6(b/c): PC1–3 over time and the robot's x, y (left), and the 3-D state space
/// (right), coloured by cue.
pub fn fig6_pca(path: &Path, condition: Condition, trace: &StateTrace) -> PlotResult {
    let (pcs, explained) = principal_components(trace);
    let root = SVGBackend::new(path, (1200, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(640);
    let rows = left.split_evenly((4, 1));
    let t_max = pcs.len() as f64;
    for (k, panel) in rows.iter().enumerate() {
        let values: Vec<f64> = if k < 3 {
            pcs.iter().map(|p| p[k]).collect()
        } else {
            trace.positions.iter().flat_map(|&(x, y)| [x, y]).collect()
        };
        let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let pad = (hi - lo).max(1e-9) * 0.05;
        let caption = if k < 3 {
            format!("PC{} ({:.1} % of variance)", k + 1, 100.0 * explained[k])
        } else {
            "robot x (thick), y (thin), cm".to_string()
        };
        let mut chart = ChartBuilder::on(panel)
            .caption(caption, ("sans-serif", 13))
            .margin(4)
            .y_label_area_size(44)
            .x_label_area_size(if k == 3 { 26 } else { 8 })
            .build_cartesian_2d(0.0..t_max, lo - pad..hi + pad)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .y_labels(3)
            .x_labels(if k == 3 { 6 } else { 0 })
            .draw()?;
        for (rows, cue) in episodes(trace) {
            let (start, end) = (rows.start, rows.end);
            let colour = cue_colour(cue);
            if k < 3 {
                chart.draw_series(LineSeries::new(
                    (start..end).map(|i| (i as f64, pcs[i][k])),
                    colour.stroke_width(2),
                ))?;
            } else {
                chart.draw_series(LineSeries::new(
                    (start..end).map(|i| (i as f64, trace.positions[i].0)),
                    colour.stroke_width(2),
                ))?;
                chart.draw_series(LineSeries::new(
                    (start..end).map(|i| (i as f64, trace.positions[i].1)),
                    colour.mix(0.5).stroke_width(1),
                ))?;
            }
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(start as f64, lo - pad), (start as f64, hi + pad)],
                RGBColor(230, 190, 0).stroke_width(1),
            )))?;
        }
    }
    let range = |k: usize| {
        let lo = pcs.iter().map(|p| p[k]).fold(f64::INFINITY, f64::min);
        let hi = pcs.iter().map(|p| p[k]).fold(f64::NEG_INFINITY, f64::max);
        lo..hi.max(lo + 1e-9)
    };
    let mut chart = ChartBuilder::on(&right)
        .caption(
            format!(
                "{}: reservoir states, PC1–PC3 (black: left cue, blue: right cue)",
                condition.name()
            ),
            ("sans-serif", 14),
        )
        .margin(16)
        .build_cartesian_3d(range(0), range(1), range(2))?;
    chart.with_projection(|mut p| {
        p.yaw = 0.6;
        p.pitch = 0.35;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart.configure_axes().draw()?;
    for (rows, cue) in episodes(trace) {
        chart.draw_series(LineSeries::new(
            rows.map(|i| (pcs[i][0], pcs[i][1], pcs[i][2])),
            cue_colour(cue).stroke_width(2),
        ))?;
    }
    root.present()?;
    Ok(())
}

/// The rows of each non-empty episode in a state trace, with its cue.
fn episodes(trace: &StateTrace) -> impl Iterator<Item = (std::ops::Range<usize>, usize)> + '_ {
    let ends = trace
        .episode_starts
        .iter()
        .skip(1)
        .copied()
        .chain(std::iter::once(trace.cues.len()));
    trace
        .episode_starts
        .iter()
        .copied()
        .zip(ends)
        .filter(|(start, end)| start < end)
        .map(|(start, end)| (start..end, trace.cues[start]))
}
