//! SVG line plots of target vs predicted series, shared by the time-series examples.

use std::path::Path;

use plotters::prelude::*;

/// Draws one panel per `(title, target, predicted)` into an SVG at `path`.
pub fn target_vs_predicted(
    path: &Path,
    panels: &[(&str, &[f64], &[f64])],
) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (900, 280 * panels.len() as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    for (area, (title, target, predicted)) in
        root.split_evenly((panels.len(), 1)).iter().zip(panels)
    {
        let values = target.iter().chain(predicted.iter());
        let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
        let pad = 0.05 * (hi - lo).max(1e-9);
        let mut chart = ChartBuilder::on(area)
            .caption(*title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0..target.len().max(predicted.len()), (lo - pad)..(hi + pad))?;
        chart.configure_mesh().x_desc("step").draw()?;
        chart
            .draw_series(LineSeries::new(
                target.iter().copied().enumerate(),
                BLACK.stroke_width(2),
            ))?
            .label("target")
            .legend(|(x, y)| PathElement::new([(x, y), (x + 20, y)], BLACK));
        let red = RGBColor(220, 40, 30);
        chart
            .draw_series(LineSeries::new(predicted.iter().copied().enumerate(), red))?
            .label("predicted")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], red));
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE)
            .draw()?;
    }
    root.present()?;
    Ok(())
}
