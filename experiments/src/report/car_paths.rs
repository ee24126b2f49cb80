//! The paper's Fig. 4: the paths a car drove against its target paths, one panel per target
//! path, one colour per method.

use std::path::Path;

use anyhow::{ensure, Context, Result};
use plotters::prelude::*;

use llpm_core::plots::draw::{create_parent, ensure_font, format_value, padded, FONT};

const PANEL_SIZE: (u32, u32) = (760, 720);

/// One panel: a target path and the traces driven along it.
#[derive(Debug, Clone)]
pub struct PathPanel {
    /// The panel's title, e.g. "target path I".
    pub title: String,
    /// The target path, (x, y) in metres.
    pub target: Vec<[f64; 2]>,
    /// The traces: (method, its colour index, driven (x, y) points).
    pub traces: Vec<(String, usize, Vec<[f64; 2]>)>,
}

/// The colour of method `i` (LLPM first, in black as in the paper; GAIfO blue).
pub fn method_color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 6] = [
        RGBColor(0, 0, 0),
        RGBColor(31, 119, 180),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
    ];
    COLORS[i % COLORS.len()]
}

/// Draws the panels side by side into `out_png`: each trace a line in its method's colour,
/// the target path dashed red on top, axes in metres at equal scale.
///
/// # Errors
/// No panel, an empty target path, no font, or a PNG that cannot be written.
pub fn car_paths(panels: &[PathPanel], title: &str, out_png: &Path) -> Result<()> {
    ensure!(!panels.is_empty(), "no target path to draw");
    ensure_font()?;
    create_parent(out_png)?;
    let width = PANEL_SIZE.0 * panels.len() as u32;
    let root = BitMapBackend::new(out_png, (width, PANEL_SIZE.1)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 26))?;
    for (area, panel) in root.split_evenly((1, panels.len())).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present()
        .with_context(|| format!("writing {out_png:?}"))?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    panel: &PathPanel,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    ensure!(
        !panel.target.is_empty(),
        "{}: empty target path",
        panel.title
    );
    let points = panel
        .target
        .iter()
        .chain(panel.traces.iter().flat_map(|t| t.2.iter()))
        .filter(|p| p[0].is_finite() && p[1].is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in points {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    // Equal scale: both axes span the larger of the two extents.
    let span = (x1 - x0).max(y1 - y0).max(1e-3);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let x = padded(cx - span / 2.0, cx + span / 2.0, 0.06);
    let y = padded(cy - span / 2.0, cy + span / 2.0, 0.06);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, (FONT, 20))
        .margin(14)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_label_formatter(&|v| format_value(*v))
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let mut labelled = Vec::new();
    for (method, color, trace) in &panel.traces {
        let style = method_color(*color).stroke_width(1);
        let series =
            chart.draw_series(LineSeries::new(trace.iter().map(|p| (p[0], p[1])), style))?;
        if !labelled.contains(method) {
            labelled.push(method.clone());
            series
                .label(method.as_str())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    let target_style = RGBColor(214, 39, 40).stroke_width(2);
    chart
        .draw_series(DashedLineSeries::new(
            panel.target.iter().map(|p| (p[0], p[1])),
            8,
            6,
            target_style,
        ))?
        .label("target path")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], target_style));
    chart
        .configure_series_labels()
        .label_font((FONT, 15))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()?;
    Ok(())
}
