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
type GoalSeries<'a> = (String, RGBColor, GoalFn<'a>);
/// The goals of a run in a bin.
type GoalFn<'a> = Box<dyn Fn(&RunResult, usize) -> f64 + 'a>;

/// What the figures say about the run they come from.
#[derive(Debug, Clone)]
pub struct FigureContext {
    /// Appended to titles: " (smoke test)" for `--quick`, else empty.
    pub note: String,
    /// The ε schedule's switch points and the ε after each.
    pub switches: Vec<(u64, f64)>,
    /// Routes K.
    pub routes: usize,
}

/// A condition as the paper's panels name it.
pub fn condition_title(condition: Condition) -> &'static str {
    match condition {
        Condition::Esn => "ESN (ρ = 0.9)",
        Condition::Memoryless => "memoryless (W = 0)",
        Condition::Feedforward => "feedforward (W = 0, α = 1)",
    }
}

/// The cue's name in legends: "left cue" / "right cue" for K = 2, "route r cue" else.
fn cue_label(route: usize, routes: usize) -> String {
    let name = crate::output::route_name(route, routes);
    match name.strip_prefix("route") {
        Some(r) => format!("route {r} cue"),
        None => format!("{name} cue"),
    }
}

/// Fig. 5: mean ± std over runs of goals per bin, left and right cue, one panel per
/// condition (the paper's panels); then, for each control condition, a panel split by
/// each run's *preferred* cue instead — a memoryless agent masters one side, but which
/// side differs from run to run, so the per-cue means of (b) hide it.
pub fn fig5(
    path: &Path,
    conditions: &[Condition],
    results: &[RunResult],
    context: &FigureContext,
) -> PlotResult {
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
    let k = context.routes;
    let mut letters = (b'a'..).map(char::from);
    for (panel, &condition) in panels.iter().zip(conditions) {
        let title = format!(
            "({}) {}{} — goals by cue",
            letters.next().unwrap_or('?'),
            condition_title(condition),
            context.note
        );
        let series: Vec<GoalSeries> = (0..k)
            .map(|cue| {
                let goals: GoalFn =
                    Box::new(move |r: &RunResult, b: usize| f64::from(r.goals[b][cue]));
                (cue_label(cue, k), cue_colour(cue), goals)
            })
            .collect();
        goals_panel(panel, &title, condition, results, y_max, &series, context)?;
    }
    for (panel, &condition) in panels[conditions.len()..].iter().zip(&controls) {
        let title = format!(
            "({}) {}{} — by each run's preferred cue (most goals, last 20k decisions)",
            letters.next().unwrap_or('?'),
            condition_title(condition),
            context.note
        );
        let preferred = |r: &RunResult, b: usize| f64::from(r.goals[b][preferred_cue(r)]);
        // The other cues' goals, averaged (K = 2: the one other cue).
        let other = |r: &RunResult, b: usize| {
            let p = preferred_cue(r);
            let others = r.goals[b].iter().enumerate().filter(|&(c, _)| c != p);
            others.map(|(_, &g)| f64::from(g)).sum::<f64>() / (r.goals[b].len() - 1) as f64
        };
        let other_label = if k == 2 {
            "other cue"
        } else {
            "other cues (mean)"
        };
        let series: Vec<GoalSeries> = vec![
            (
                "preferred cue".into(),
                RGBColor(200, 60, 30),
                Box::new(preferred),
            ),
            (other_label.into(), RGBColor(120, 120, 120), Box::new(other)),
        ];
        goals_panel(panel, &title, condition, results, y_max, &series, context)?;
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
    context: &FigureContext,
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
            format!("{title}; bands: ± one std over {} runs", runs.len()),
            ("sans-serif", 16),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.0..x_max.max(1.0), 0.0..(f64::from(y_max) * 1.1))?;
    chart
        .configure_mesh()
        .x_desc("decisions")
        .y_desc("goals per 2 000 decisions")
        .x_label_formatter(&|x| format!("{}k", (x / 1000.0).round()))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    // Dotted lines where ε switches, labelled with the ε that follows.
    let top = f64::from(y_max) * 1.1;
    for &(at, epsilon) in &context.switches {
        let x = at as f64;
        if x >= x_max {
            continue;
        }
        let dots = (0..40).filter(|i| i % 2 == 0).map(|i| {
            let y0 = top * f64::from(i) / 40.0;
            PathElement::new(vec![(x, y0), (x, y0 + top / 40.0)], RGBColor(90, 90, 90))
        });
        chart.draw_series(dots)?;
        chart.draw_series(std::iter::once(Text::new(
            format!("ε {epsilon}"),
            (x + x_max * 0.004, top * 0.97),
            ("sans-serif", 11).into_font(),
        )))?;
    }
    for (label, colour, goals) in series {
        let (colour, label) = (*colour, label.clone());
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
/// condition, coloured by cue, the same number of episodes per cue in each panel; a
/// legend for colours and end markers, the routes' names in the arena, a 20 cm scale.
pub fn fig6_trajectories(
    path: &Path,
    arena: &Arena,
    conditions: &[Condition],
    results: &[RunResult],
    decisions: u64,
    context: &FigureContext,
) -> PlotResult {
    let rows = conditions.len();
    let a = arena.interior;
    let aspect = (a.y_max - a.y_min) / (a.x_max - a.x_min);
    let panel_w = 260u32;
    let panel_h = (panel_w as f64 * aspect * 0.9 + 60.0) as u32;
    let legend_h = 56u32;
    let root = SVGBackend::new(
        path,
        (
            panel_w * STAGES.len() as u32,
            legend_h + panel_h * rows as u32,
        ),
    )
    .into_drawing_area();
    root.fill(&WHITE)?;
    let (legend, body) = root.split_vertically(legend_h);
    draw_trajectory_legend(&legend, context)?;
    let panels = body.split_evenly((rows, STAGES.len()));
    for (row, &condition) in conditions.iter().enumerate() {
        let Some(result) = results
            .iter()
            .find(|r| r.condition == condition && !r.trajectories.is_empty())
        else {
            continue;
        };
        for (stage, fraction) in STAGES.iter().enumerate() {
            let panel = &panels[row * STAGES.len() + stage];
            let shown = result
                .trajectories
                .iter()
                .filter(|t| t.stage == stage)
                .count();
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!(
                        "{}, run {}: {} paths from decision {}",
                        condition.name(),
                        result.run,
                        shown,
                        (fraction * decisions as f64) as u64
                    ),
                    ("sans-serif", 12),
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
            draw_route_names(&mut chart, arena)?;
            // A 20 cm scale bar in the bottom-left corner.
            let (x0, y0) = (a.x_min + 3.0, a.y_min + 3.0);
            chart.draw_series(std::iter::once(PathElement::new(
                vec![(x0, y0), (x0 + 20.0, y0)],
                BLACK.stroke_width(3),
            )))?;
            chart.draw_series(std::iter::once(Text::new(
                "20 cm",
                (x0 + 3.0, y0 + 6.0),
                ("sans-serif", 10).into_font(),
            )))?;
            for t in result.trajectories.iter().filter(|t| t.stage == stage) {
                let colour = cue_colour(t.cue);
                chart.draw_series(LineSeries::new(
                    t.path.iter().map(|p| (p.x, p.y)),
                    colour.stroke_width(1),
                ))?;
                if let Some(end) = t.path.last() {
                    draw_end_marker(&mut chart, (end.x, end.y), t.outcome, colour)?;
                }
            }
        }
    }
    root.present()?;
    Ok(())
}

/// Success ends in a dot, a crash in a cross, a time-out (or wrong route) in a ring.
fn draw_end_marker<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    at: (f64, f64),
    outcome: Outcome,
    colour: RGBColor,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    match outcome {
        Outcome::Success => {
            chart.draw_series(std::iter::once(Circle::new(at, 3, colour.filled())))?
        }
        Outcome::Collision => {
            chart.draw_series(std::iter::once(Cross::new(at, 4, colour.stroke_width(2))))?
        }
        Outcome::Timeout | Outcome::WrongSide => {
            chart.draw_series(std::iter::once(Circle::new(at, 4, colour.stroke_width(1))))?
        }
    };
    Ok(())
}

/// Names the routes where the robot takes them: K = 2, "left" on +x (east: the robot's
/// left as it starts facing south) and "right" on −x; else the lane numbers.
fn draw_route_names<DB: DrawingBackend>(
    chart: &mut ChartContext<
        '_,
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    arena: &Arena,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let k = arena.routes();
    let y = arena.band.1 + 2.0;
    let labels: Vec<(String, f64)> = if k == 2 {
        let o = &arena.obstacles[0];
        vec![
            (
                "left (+x)".to_string(),
                (o.x_max + arena.interior.x_max) / 2.0 - 9.0,
            ),
            (
                "right (−x)".to_string(),
                (o.x_min + arena.interior.x_min) / 2.0 - 9.0,
            ),
        ]
    } else {
        (0..k)
            .map(|r| (format!("{r}"), arena.route_centre(r) - 1.5))
            .collect()
    };
    chart.draw_series(labels.into_iter().map(|(text, x)| {
        Text::new(
            text,
            (x, y),
            ("sans-serif", 10).into_font().color(&RGBColor(90, 90, 90)),
        )
    }))?;
    Ok(())
}

/// The legend strip above the trajectory panels.
fn draw_trajectory_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    context: &FigureContext,
) -> Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let font = ("sans-serif", 13).into_font();
    area.draw(&Text::new(
        format!(
            "Fig. 6(a){}: robot paths at four stages of learning",
            context.note
        ),
        (10, 6),
        ("sans-serif", 14).into_font(),
    ))?;
    let mut x = 10;
    for cue in 0..context.routes {
        let colour = cue_colour(cue);
        area.draw(&PathElement::new(
            vec![(x, 36), (x + 20, 36)],
            colour.stroke_width(2),
        ))?;
        area.draw(&Text::new(
            cue_label(cue, context.routes),
            (x + 24, 30),
            font.clone(),
        ))?;
        x += 105;
    }
    x += 10;
    let grey = RGBColor(60, 60, 60);
    area.draw(&Circle::new((x, 36), 3, grey.filled()))?;
    area.draw(&Text::new("success", (x + 8, 30), font.clone()))?;
    area.draw(&Cross::new((x + 80, 36), 4, grey.stroke_width(2)))?;
    area.draw(&Text::new("collision", (x + 88, 30), font.clone()))?;
    area.draw(&Circle::new((x + 170, 36), 4, grey.stroke_width(1)))?;
    area.draw(&Text::new("time-out", (x + 178, 30), font))?;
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
pub fn fig6_pca(
    path: &Path,
    condition: Condition,
    source: &str,
    trace: &StateTrace,
    context: &FigureContext,
) -> PlotResult {
    let (pcs, explained) = principal_components(trace);
    let root = SVGBackend::new(path, (1200, 640)).into_drawing_area();
    root.fill(&WHITE)?;
    let (header, root) = root.split_vertically(40);
    header.draw(&Text::new(
        format!(
            "Fig. 6(b/c){}: reservoir states of {source}, {} late greedy episodes (5 per cue), cue steps removed",
            context.note,
            trace.episode_starts.len()
        ),
        (10, 12),
        ("sans-serif", 14).into_font(),
    ))?;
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
        let y_desc = if k < 3 {
            format!("PC{} ({:.1} %)", k + 1, 100.0 * explained[k])
        } else {
            "x thick, y thin (cm)".to_string()
        };
        let mut chart = ChartBuilder::on(panel)
            .margin(4)
            .y_label_area_size(58)
            .x_label_area_size(if k == 3 { 40 } else { 8 })
            .build_cartesian_2d(0.0..t_max, lo - pad..hi + pad)?;
        let x_desc = if k == 3 {
            "decision index within the late greedy episodes (cue steps removed); yellow: episode starts"
        } else {
            ""
        };
        chart
            .configure_mesh()
            .disable_mesh()
            .y_desc(y_desc)
            .x_desc(x_desc)
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_label_formatter(&|y| format!("{y:.1}"))
            .y_labels(3)
            .x_labels(if k == 3 { 8 } else { 0 })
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
                "{}: axes PC1 ({:.0} %), PC2 ({:.0} %), PC3 ({:.0} %); colour: cue as in Fig. 6(a)",
                condition_title(condition),
                100.0 * explained[0],
                100.0 * explained[1],
                100.0 * explained[2]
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
