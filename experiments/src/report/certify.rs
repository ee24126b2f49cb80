//! The plot of `llpm certify`: V along the first closed-loop rollouts over time, on a log
//! scale, with the empirical region of attraction's level `ℓ*` and the goal neighbourhood.

use std::path::Path;

use anyhow::{Context, Result};
use plotters::prelude::*;

use crate::certify::Certificate;
use llpm_core::plots::draw::{
    create_parent, ensure_font, format_value, CURVE_COLOR, EXPERT_COLOR, FONT, RANDOM_COLOR,
};

/// Draws `certificate`'s traces into `out_png`.
///
/// # Errors
/// When no font is found or the PNG cannot be written.
pub fn certify_plot(certificate: &Certificate, out_png: &Path) -> Result<()> {
    ensure_font()?;
    create_parent(out_png)?;
    let c = certificate;
    // Log scale: V is floored at a hundredth of the goal neighbourhood (V may reach 0).
    let floor = (c.v_goal * 1e-2).max(1e-9);
    let steps = c.traces.iter().map(Vec::len).max().unwrap_or(1).max(2);
    let v_max = c
        .traces
        .iter()
        .flatten()
        .fold(c.roa_level.max(floor * 10.0), |m, &v| m.max(v));
    let root = BitMapBackend::new(out_png, (900, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "{} {}: V along {} of {} closed-loop rollouts; V decreased on {:.1}% of steps",
        c.env,
        c.method,
        c.traces.len(),
        c.episodes,
        100.0 * c.decrease_fraction
    );
    let mut chart = ChartBuilder::on(&root)
        .caption(title, (FONT, 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(70)
        .build_cartesian_2d(0f64..(steps - 1) as f64, (floor..v_max * 1.5).log_scale())?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("V(s) (log)")
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 14))
        .draw()?;
    for trace in &c.traces {
        let points = trace
            .iter()
            .enumerate()
            .map(|(t, &v)| (t as f64, v.max(floor)));
        chart.draw_series(LineSeries::new(
            points,
            CURVE_COLOR.mix(0.6).stroke_width(1),
        ))?;
    }
    let mut level = |v: f64, color: RGBColor, label: String| -> Result<()> {
        chart
            .draw_series(LineSeries::new(
                [(0.0, v.max(floor)), ((steps - 1) as f64, v.max(floor))],
                color.stroke_width(2),
            ))?
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(2)));
        Ok(())
    };
    level(
        c.roa_level,
        RANDOM_COLOR,
        format!(
            "ℓ* = {}: {{V ≤ ℓ*}} always decreased",
            format_value(c.roa_level)
        ),
    )?;
    level(
        c.v_goal,
        EXPERT_COLOR,
        format!("goal neighbourhood V ≤ {}", format_value(c.v_goal)),
    )?;
    chart
        .configure_series_labels()
        .label_font((FONT, 14))
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()
        .with_context(|| format!("writing {out_png:?}"))?;
    Ok(())
}
