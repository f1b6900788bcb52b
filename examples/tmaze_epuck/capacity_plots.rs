//! The sweep's figures: capacity against reservoir size (log x, with the memoryless
//! floor) and the mean greedy success over size × K.

use std::path::Path;

use plotters::prelude::*;

use crate::capacity::{MEAN_THRESHOLD, ROUTE_THRESHOLD, SizeRow};
use crate::experiment::Condition;
use crate::sweep::Sweep;

type PlotResult = Result<(), Box<dyn std::error::Error>>;

/// `capacity.svg`: per condition with several sizes, capacity (largest K held) against
/// units on a log axis; the memoryless floor as a dashed line.
pub fn curve(path: &Path, rows: &[SizeRow], sweep: &Sweep, note: &str) -> PlotResult {
    let root = SVGBackend::new(path, (720, 460)).into_drawing_area();
    root.fill(&WHITE)?;
    let min_u = rows.iter().map(|r| r.units).min().unwrap_or(1) as f64;
    let max_u = rows.iter().map(|r| r.units).max().unwrap_or(2) as f64;
    let k_max = sweep.routes.iter().copied().max().unwrap_or(2) as f64;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "Navigation attractors held vs reservoir size{note}: largest K with mean greedy success ≥ {:.0} %, every route ≥ {:.0} %",
                100.0 * MEAN_THRESHOLD,
                100.0 * ROUTE_THRESHOLD
            ),
            ("sans-serif", 13),
        )
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(48)
        .build_cartesian_2d((min_u / 1.3..max_u * 1.3).log_scale(), -0.3..k_max + 1.0)?;
    chart
        .configure_mesh()
        .x_desc("reservoir units (log scale)")
        .y_desc("capacity K (routes held)")
        .x_labels(0)
        .x_label_formatter(&|_| String::new())
        .y_label_formatter(&|y| format!("{y:.0}"))
        .y_labels(k_max as usize + 2)
        .disable_x_mesh()
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    // Ticks at the swept sizes only.
    let mut sizes: Vec<usize> = rows.iter().map(|r| r.units).collect();
    sizes.sort_unstable();
    sizes.dedup();
    for &u in &sizes {
        let x = u as f64;
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, 0.0), (x, k_max + 1.0)],
            RGBColor(225, 225, 225),
        )))?;
        chart.draw_series(std::iter::once(Text::new(
            format!("{u}"),
            (x / 1.06, -0.12),
            ("sans-serif", 12).into_font(),
        )))?;
    }
    let floor = rows.iter().find(|r| {
        r.condition == Condition::Memoryless && !sweep.conditions.contains(&Condition::Memoryless)
    });
    let colours = [
        RGBColor(30, 90, 220),
        RGBColor(200, 60, 30),
        RGBColor(40, 160, 60),
    ];
    for (i, &condition) in sweep.conditions.iter().enumerate() {
        let colour = colours[i % colours.len()];
        let points: Vec<(f64, f64)> = rows
            .iter()
            .filter(|r| r.condition == condition)
            .map(|r| (r.units as f64, r.capacity as f64))
            .collect();
        chart
            .draw_series(LineSeries::new(points.clone(), colour.stroke_width(2)))?
            .label(format!(
                "{} (mean of {} seeds per K)",
                condition.name(),
                sweep.seeds
            ))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
            });
        chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
    }
    if let Some(f) = floor {
        let grey = RGBColor(110, 110, 110);
        let y = f.capacity as f64;
        let dashes: Vec<_> = (0..40)
            .filter(|i| i % 2 == 0)
            .map(|i| {
                let at = |j: f64| (min_u / 1.3) * ((max_u * 1.69 / min_u).powf(j / 40.0));
                vec![(at(f64::from(i)), y), (at(f64::from(i) + 1.0), y)]
            })
            .collect();
        chart
            .draw_series(
                dashes
                    .into_iter()
                    .map(|d| PathElement::new(d, grey.stroke_width(2))),
            )?
            .label(format!("memoryless floor (W = 0, {} units)", f.units))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], grey.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// `capacity_heatmap.svg`: mean greedy success per (size, K), one row per condition and
/// size, with the value printed in each cell (bold frame: the K is held).
pub fn heatmap(path: &Path, rows: &[SizeRow], sweep: &Sweep, note: &str) -> PlotResult {
    let cols = sweep.routes.len();
    let cell_w = 110;
    let cell_h = 34;
    let left = 170;
    let top = 60;
    let width = left + cell_w * cols as u32 + 30;
    let height = top + cell_h * rows.len() as u32 + 50;
    let root = SVGBackend::new(path, (width, height)).into_drawing_area();
    root.fill(&WHITE)?;
    let font = ("sans-serif", 14).into_font();
    root.draw(&Text::new(
        format!(
            "Mean greedy success over {} seeds{note} (frame: K held)",
            sweep.seeds
        ),
        (10, 14),
        ("sans-serif", 15).into_font(),
    ))?;
    for (j, k) in sweep.routes.iter().enumerate() {
        let x = left as i32 + j as i32 * cell_w as i32 + 40;
        root.draw(&Text::new(
            format!("K = {k}"),
            (x, top as i32 - 22),
            font.clone(),
        ))?;
    }
    root.draw(&Text::new(
        "condition, units",
        (10, top as i32 - 22),
        font.clone(),
    ))?;
    for (i, r) in rows.iter().enumerate() {
        let y = top as i32 + i as i32 * cell_h as i32;
        root.draw(&Text::new(
            format!("{} {}", r.condition.name(), r.units),
            (10, y + 10),
            font.clone(),
        ))?;
        for (j, c) in r.cells.iter().enumerate() {
            let x = left as i32 + j as i32 * cell_w as i32;
            let v = c.mean.clamp(0.0, 1.0);
            // White (0) to dark blue (1).
            let shade = |lo: f64, hi: f64| (lo + (hi - lo) * v) as u8;
            let fill = RGBColor(shade(250.0, 20.0), shade(250.0, 70.0), shade(250.0, 170.0));
            root.draw(&Rectangle::new(
                [(x, y), (x + cell_w as i32 - 2, y + cell_h as i32 - 2)],
                fill.filled(),
            ))?;
            if c.passes() {
                root.draw(&Rectangle::new(
                    [(x, y), (x + cell_w as i32 - 2, y + cell_h as i32 - 2)],
                    BLACK.stroke_width(3),
                ))?;
            }
            let text_colour = if v > 0.55 { WHITE } else { BLACK };
            root.draw(&Text::new(
                format!("{:.0} ± {:.0} %", 100.0 * c.mean, 100.0 * c.std),
                (x + 18, y + 10),
                font.clone().color(&text_colour),
            ))?;
        }
    }
    root.draw(&Text::new(
        format!(
            "held: mean ≥ {:.0} % and every route ≥ {:.0} %",
            100.0 * MEAN_THRESHOLD,
            100.0 * ROUTE_THRESHOLD
        ),
        (10, (top + cell_h * rows.len() as u32 + 16) as i32),
        font,
    ))?;
    root.present()?;
    Ok(())
}
