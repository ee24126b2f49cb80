//! Learning curves of a run from its `metrics.csv`: normalized score, return of the optimised
//! reward and episode length against env steps.

use std::path::Path;

use anyhow::{bail, ensure, Context, Result};
use llpm_nn::files::CsvTable;
use plotters::prelude::*;

use super::draw::{
    create_parent, ensure_font, format_count, format_value, padded, CURVE_COLOR, EXPERT_COLOR,
    FONT, RANDOM_COLOR,
};

/// Learning-curve image size in pixels (three stacked panels).
const CURVE_SIZE: (u32, u32) = (1000, 1100);
/// Curves with fewer points than this also get a marker per point.
const MARKER_MAX_POINTS: usize = 60;

/// Draws the learning curves of one run: normalized score (with dashed lines at 1 = expert
/// and 0 = random), return of the optimised reward, and episode length, each against env
/// steps, as three panels of one PNG.
///
/// `metrics_csv` is a run's `metrics.csv` (see `train::metrics::COLUMNS`); a `NaN` (an
/// iteration without finished episodes) is skipped, and a panel whose column holds no
/// finite value says so instead of drawing a curve.
///
/// # Errors
/// When the file cannot be read, lacks one of the columns `env_steps`, `normalized_score`,
/// `reward_return`, `episode_length`, holds a value that is not a number, when no font is
/// found (the message lists the paths tried), or when the PNG cannot be written.
pub fn learning_curve(metrics_csv: &Path, out_png: &Path, title: &str) -> Result<()> {
    let panels = [
        ("normalized_score", "normalized score"),
        ("reward_return", "return (optimised reward)"),
        ("episode_length", "episode length"),
    ];
    let columns: Vec<&str> = panels.iter().map(|(c, _)| *c).collect();
    let metrics = read_metrics(metrics_csv, &columns)?;
    ensure_font()?;
    create_parent(out_png)?;

    let root = BitMapBackend::new(out_png, CURVE_SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(title, (FONT, 28))?;
    let x_range = padded(metrics.steps_min, metrics.steps_max, 0.02);
    for (area, (points, (_, label))) in root
        .split_evenly((panels.len(), 1))
        .iter()
        .zip(metrics.points.iter().zip(panels))
    {
        let references = label == "normalized score";
        draw_curve_panel(area, x_range, points, label, references)?;
    }
    root.present()
        .with_context(|| format!("writing {out_png:?}"))?;
    Ok(())
}

/// The columns a learning curve needs: for each wanted column the points
/// `(env_steps, value)` where both are finite, and the range of the finite env steps.
struct Metrics {
    points: Vec<Vec<(f64, f64)>>,
    steps_min: f64,
    steps_max: f64,
}

fn read_metrics(path: &Path, wanted: &[&str]) -> Result<Metrics> {
    let table = CsvTable::read(path)?;
    let Some(header) = table.header() else {
        bail!("{path:?}: empty, expected a header line starting `iteration,env_steps,`");
    };
    let column = |name: &str| {
        header
            .cells()
            .position(|h| h == name)
            .with_context(|| format!("{path:?}: no `{name}` column in the header"))
    };
    let steps_col = column("env_steps")?;
    let cols = wanted
        .iter()
        .map(|name| column(name))
        .collect::<Result<Vec<_>>>()?;

    let mut points = vec![Vec::new(); cols.len()];
    let (mut steps_min, mut steps_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for row in table.rows() {
        ensure!(
            row.len() == header.len(),
            table.line_error(
                row.line(),
                format!(
                    "{} fields, expected {} as in the header",
                    row.len(),
                    header.len()
                )
            )
        );
        // NaN is how a row says "no value": parsed, then skipped.
        let value = |col: usize| -> Result<f64> {
            let cell = row.get(col).unwrap_or_default();
            cell.parse::<f64>().map_err(|_| {
                table
                    .cell_error(row.line(), col, format!("`{cell}` is not a number"))
                    .into()
            })
        };
        let steps = value(steps_col)?;
        if !steps.is_finite() {
            continue;
        }
        steps_min = steps_min.min(steps);
        steps_max = steps_max.max(steps);
        for (curve, &col) in points.iter_mut().zip(&cols) {
            let y = value(col)?;
            if y.is_finite() {
                curve.push((steps, y));
            }
        }
    }
    if steps_min > steps_max {
        (steps_min, steps_max) = (0.0, 1.0);
    }
    Ok(Metrics {
        points,
        steps_min,
        steps_max,
    })
}

/// One learning-curve panel; `references` adds the dashed expert (1) and random (0) lines.
fn draw_curve_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    x_range: (f64, f64),
    points: &[(f64, f64)],
    label: &str,
    references: bool,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let (mut lo, mut hi) = points
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &(_, y)| {
            (lo.min(y), hi.max(y))
        });
    if references {
        (lo, hi) = (lo.min(0.0), hi.max(1.0));
    }
    if lo > hi {
        (lo, hi) = (0.0, 1.0);
    }
    let y_range = padded(lo, hi, 0.08);

    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
    chart
        .configure_mesh()
        .x_desc("env steps")
        .y_desc(label)
        .x_label_formatter(&|v| format_count(*v))
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 15))
        .axis_desc_style((FONT, 18))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;

    if references {
        for (y, color, name) in [
            (1.0, EXPERT_COLOR, "expert (1)"),
            (0.0, RANDOM_COLOR, "random (0)"),
        ] {
            let style = color.stroke_width(2);
            chart
                .draw_series(DashedLineSeries::new(
                    [(x_range.0, y), (x_range.1, y)],
                    10,
                    6,
                    style,
                ))?
                .label(name)
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    let style = CURVE_COLOR.stroke_width(2);
    chart.draw_series(LineSeries::new(points.iter().copied(), style))?;
    if points.len() < MARKER_MAX_POINTS {
        chart.draw_series(
            points
                .iter()
                .map(|&p| Circle::new(p, 3, CURVE_COLOR.filled())),
        )?;
    }
    if points.is_empty() {
        let at = ((x_range.0 + x_range.1) / 2.0, (y_range.0 + y_range.1) / 2.0);
        let style = TextStyle::from((FONT, 20).into_font())
            .color(&RGBColor(100, 100, 100))
            .pos(plotters::style::text_anchor::Pos::new(
                plotters::style::text_anchor::HPos::Center,
                plotters::style::text_anchor::VPos::Center,
            ));
        chart.draw_series([Text::new("no finished episodes", at, style)])?;
    }
    if references {
        chart
            .configure_series_labels()
            .label_font((FONT, 15))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .position(SeriesLabelPosition::LowerRight)
            .draw()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::super::draw::tests::assert_png;
    use super::*;

    const HEADER: &str = "iteration,env_steps,wall_s,fps,episodes,reward_return,task_return,\
normalized_score,episode_length,pg_loss,v_loss,entropy,approx_kl,clip_frac,explained_var,lr,\
disc_loss,disc_d_expert,disc_d_learner";

    /// A metrics.csv of `rows` iterations; every fourth has no finished episode (NaN).
    /// `score` gives the normalized score of iteration `i`.
    fn write_metrics(path: &Path, rows: usize, score: impl Fn(usize) -> f64) {
        let mut text = format!("{HEADER}\n");
        for i in 0..rows {
            let steps = 2048 * (i + 1);
            let (ret, score, len) = if i % 4 == 3 {
                (f64::NAN, f64::NAN, f64::NAN)
            } else {
                let t = i as f64 / rows as f64;
                (-80.0 + 95.0 * t, score(i), 40.0 + 160.0 * t)
            };
            text.push_str(&format!(
                "{i},{steps},{},1000,{},{ret},{},{score},{len},0.01,1.0,2.8,0.01,0.1,0.5,0.0003,NaN,NaN,NaN\n",
                0.05 * i as f64,
                if ret.is_nan() { 0 } else { 5 },
                3.0 * ret
            ));
        }
        std::fs::write(path, text).unwrap();
    }

    #[test]
    fn learning_curve_writes_a_png_skipping_nan_rows() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, png) = (
            dir.path().join("metrics.csv"),
            dir.path().join("plots/curve.png"),
        );
        write_metrics(&csv, 40, |i| -0.1 + 1.2 * (i as f64 / 40.0));
        learning_curve(&csv, &png, "car, llpm, seed 0").unwrap();
        assert_png(&png, 20_000);
        // The series drawn: every row but the NaN ones (each fourth), at its env steps.
        let drawn = read_metrics(&csv, &["normalized_score", "episode_length"]).unwrap();
        for points in &drawn.points {
            let steps: Vec<f64> = points.iter().map(|p| p.0).collect();
            let expected: Vec<f64> = (0..40)
                .filter(|i| i % 4 != 3)
                .map(|i| 2048.0 * (i + 1) as f64)
                .collect();
            assert_eq!(steps, expected);
        }
        assert_eq!(drawn.points[0][1], (4096.0, -0.1 + 1.2 / 40.0));
        assert_eq!((drawn.steps_min, drawn.steps_max), (2048.0, 2048.0 * 40.0));
    }

    #[test]
    fn learning_curve_accepts_a_nan_only_column() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, png) = (dir.path().join("metrics.csv"), dir.path().join("curve.png"));
        write_metrics(&csv, 10, |_| f64::NAN);
        learning_curve(&csv, &png, "no score yet").unwrap();
        assert_png(&png, 10_000);
    }

    #[test]
    fn learning_curve_accepts_a_header_without_rows() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, png) = (dir.path().join("metrics.csv"), dir.path().join("curve.png"));
        std::fs::write(&csv, format!("{HEADER}\n")).unwrap();
        learning_curve(&csv, &png, "empty run").unwrap();
        assert_png(&png, 10_000);
    }

    #[test]
    fn learning_curve_of_a_missing_file_names_it() {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("no-such-run/metrics.csv");
        let err = learning_curve(&csv, &dir.path().join("curve.png"), "x").unwrap_err();
        let message = format!("{err:#}");
        assert!(message.contains("no-such-run/metrics.csv"), "{message}");
    }

    #[test]
    fn learning_curve_names_a_missing_column_and_a_bad_value() {
        let dir = tempfile::tempdir().unwrap();
        let (csv, png) = (dir.path().join("metrics.csv"), dir.path().join("curve.png"));
        std::fs::write(&csv, "iteration,env_steps,reward_return\n0,10,1\n").unwrap();
        let message = format!("{:#}", learning_curve(&csv, &png, "x").unwrap_err());
        assert!(message.contains("`normalized_score`"), "{message}");

        write_metrics(&csv, 3, |_| 0.5);
        let text = std::fs::read_to_string(&csv)
            .unwrap()
            .replace(",0.5,", ",oops,");
        std::fs::write(&csv, text).unwrap();
        let message = format!("{:#}", learning_curve(&csv, &png, "x").unwrap_err());
        assert!(
            message.contains("line 2") && message.contains("normalized_score"),
            "{message}"
        );
    }
}
