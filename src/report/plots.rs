//! Plots of a run, as PNG: learning curves from `metrics.csv`, and the proxy landscape `V`
//! over two observation dimensions with the expert trajectories on top.
//! Text is drawn with a TrueType font read from the system at run time (see [`FONT_PATHS`]).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use anyhow::{bail, ensure, Context, Result};
use llpm_proxy::{ExpertDataset, ProxyModel};
use llpm_sim::EnvSpec;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Where the font for plot text is looked for, in order; the first is Debian's
/// `fonts-dejavu-core`.
pub const FONT_PATHS: [&str; 5] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/noto/NotoSans-Regular.ttf",
];

/// Learning-curve image size in pixels (three stacked panels).
const CURVE_SIZE: (u32, u32) = (1000, 1100);
/// Landscape image size in pixels (heat map and colour bar).
const LANDSCAPE_SIZE: (u32, u32) = (1000, 820);
/// Landscape grid cells per axis; V is evaluated once per cell, in one batch.
const GRID: usize = 120;
/// Padding of the landscape's range on each side, as a fraction of the expert data's span.
const PAD: f64 = 0.2;
/// Curves with fewer points than this also get a marker per point.
const MARKER_MAX_POINTS: usize = 60;

const FONT: &str = "sans-serif";
const CURVE_COLOR: RGBColor = RGBColor(31, 119, 180);
const EXPERT_COLOR: RGBColor = RGBColor(44, 160, 44);
const RANDOM_COLOR: RGBColor = RGBColor(214, 39, 40);
const TRAJ_COLOR: RGBColor = RGBColor(255, 64, 64);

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

/// Draws a heat map of `V` over observation dimensions `dims` (the others fixed at the goal
/// `model.goal()`), over the expert data's range in those dimensions padded by 20%, with a
/// colour bar of the V range, the expert trajectories on top as polylines (a dot at each
/// start), and the goal marked. `names` label the two axes.
///
/// # Errors
/// When the dataset's width differs from the model's, `dims` are equal or out of range, no
/// font is found (the message lists the paths tried), or the PNG cannot be written.
pub fn landscape(
    model: &ProxyModel,
    dataset: &ExpertDataset,
    dims: (usize, usize),
    names: (&str, &str),
    out_png: &Path,
) -> Result<()> {
    let d = model.obs_dim();
    ensure!(
        dataset.obs_dim() == d,
        "landscape: the expert data has {} observation columns, the proxy model {d}",
        dataset.obs_dim()
    );
    ensure!(
        dims.0 < d && dims.1 < d && dims.0 != dims.1,
        "landscape: dims {dims:?} must be two different observation indices below {d}"
    );
    let goal = model.goal();
    let x_range = expert_range(dataset, dims.0, goal[dims.0]);
    let y_range = expert_range(dataset, dims.1, goal[dims.1]);
    let values = grid_values(model, dims, x_range, y_range);
    let (v_min, v_max) = finite_range(&values).unwrap_or((0.0, 1.0));
    let v_max = if v_max > v_min { v_max } else { v_min + 1.0 };
    ensure_font()?;
    create_parent(out_png)?;

    let root = BitMapBackend::new(out_png, LANDSCAPE_SIZE).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "proxy V({}, {}), other entries at the goal",
        names.0, names.1
    );
    let root = root.titled(&title, (FONT, 26))?;
    let (map_area, bar_area) = root.split_horizontally(LANDSCAPE_SIZE.0 - 130);

    let mut chart = ChartBuilder::on(&map_area)
        .margin(15)
        .x_label_area_size(55)
        .y_label_area_size(75)
        .build_cartesian_2d(x_range.0..x_range.1, y_range.0..y_range.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc(names.0)
        .y_desc(names.1)
        .x_label_formatter(&|v| format_value(*v))
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 16))
        .axis_desc_style((FONT, 20))
        .draw()?;

    let cell = (
        (x_range.1 - x_range.0) / GRID as f64,
        (y_range.1 - y_range.0) / GRID as f64,
    );
    chart.draw_series(values.iter().enumerate().map(|(i, &v)| {
        let (ix, iy) = (i % GRID, i / GRID);
        let x0 = x_range.0 + ix as f64 * cell.0;
        let y0 = y_range.0 + iy as f64 * cell.1;
        let color = if v.is_finite() {
            ViridisRGB::get_color_normalized(v as f64, v_min, v_max)
        } else {
            RGBColor(128, 128, 128)
        };
        Rectangle::new([(x0, y0), (x0 + cell.0, y0 + cell.1)], color.filled())
    }))?;

    let traj_style = TRAJ_COLOR.mix(0.85).stroke_width(2);
    for k in 0..dataset.num_trajectories() {
        let points: Vec<(f64, f64)> = dataset
            .trajectory(k)
            .chunks_exact(d)
            .map(|s| (s[dims.0] as f64, s[dims.1] as f64))
            .collect();
        let series = chart.draw_series(LineSeries::new(points.iter().copied(), traj_style))?;
        if k == 0 {
            series
                .label(format!(
                    "expert trajectories ({})",
                    dataset.num_trajectories()
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], traj_style));
        }
        chart.draw_series(
            points
                .first()
                .map(|&p| Circle::new(p, 4, TRAJ_COLOR.filled())),
        )?;
    }
    let g = (goal[dims.0] as f64, goal[dims.1] as f64);
    chart
        .draw_series([
            Circle::new(g, 9, WHITE.filled()),
            Circle::new(g, 9, BLACK.stroke_width(2)),
        ])?
        .label("goal s*")
        .legend(|(x, y)| Circle::new((x + 12, y), 6, BLACK.stroke_width(2)));
    chart.draw_series([Cross::new(g, 5, BLACK.stroke_width(2))])?;
    chart
        .configure_series_labels()
        .label_font((FONT, 16))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()?;

    draw_colour_bar(&bar_area, v_min, v_max)?;
    root.present()
        .with_context(|| format!("writing {out_png:?}"))?;
    Ok(())
}

/// The two observation entries a landscape of env `spec` is drawn over: the car's lateral
/// and heading errors, Acrobot's two sines, else the first two entries.
pub fn landscape_dims(spec: &EnvSpec) -> Option<(usize, usize)> {
    let by_name = |a: &str, b: &str| {
        let find = |n: &str| spec.obs_names.iter().position(|x| x == n);
        find(a).zip(find(b))
    };
    match spec.name.as_str() {
        "car" => by_name("lateral_error", "heading_error"),
        "acrobot" => by_name("sin_theta1", "sin_theta2"),
        _ => None,
    }
    .or((spec.obs_dim() >= 2).then_some((0, 1)))
}

/// [`landscape`] over [`landscape_dims`], labelled with the env's observation names.
pub fn landscape_of_env(
    model: &ProxyModel,
    dataset: &ExpertDataset,
    spec: &EnvSpec,
    out_png: &Path,
) -> Result<()> {
    let (i, j) = landscape_dims(spec).context("a landscape needs two observation entries")?;
    let names = (spec.obs_names[i].as_str(), spec.obs_names[j].as_str());
    landscape(model, dataset, (i, j), names, out_png)
}

/// The columns a learning curve needs: for each wanted column the points
/// `(env_steps, value)` where both are finite, and the range of the finite env steps.
struct Metrics {
    points: Vec<Vec<(f64, f64)>>,
    steps_min: f64,
    steps_max: f64,
}

fn read_metrics(path: &Path, wanted: &[&str]) -> Result<Metrics> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {path:?}"))?;
    let mut lines = text.lines().enumerate();
    let Some((_, header)) = lines.next() else {
        bail!("{path:?}: empty, expected a header line starting `iteration,env_steps,`");
    };
    let header: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|&h| h == name)
            .with_context(|| format!("{path:?}: no `{name}` column in the header"))
    };
    let steps_col = column("env_steps")?;
    let cols = wanted
        .iter()
        .map(|name| column(name))
        .collect::<Result<Vec<_>>>()?;

    let mut points = vec![Vec::new(); cols.len()];
    let (mut steps_min, mut steps_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for (index, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        ensure!(
            fields.len() == header.len(),
            "{path:?} line {}: {} fields, expected {} as in the header",
            index + 1,
            fields.len(),
            header.len()
        );
        let value = |col: usize| -> Result<f64> {
            fields[col].parse::<f64>().with_context(|| {
                format!(
                    "{path:?} line {}, column `{}`: {:?} is not a number",
                    index + 1,
                    header[col],
                    fields[col]
                )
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

/// A vertical colour bar from `v_min` (bottom) to `v_max` (top), labelled `V`.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    v_min: f64,
    v_max: f64,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    const STEPS: usize = 200;
    let mut bar = ChartBuilder::on(area)
        .margin_top(5)
        .margin_bottom(70)
        .margin_left(10)
        .caption("V", (FONT, 22))
        .right_y_label_area_size(80)
        .build_cartesian_2d(0.0..1.0, v_min..v_max)?
        .set_secondary_coord(0.0..1.0, v_min..v_max);
    bar.configure_mesh().disable_mesh().disable_axes().draw()?;
    bar.configure_secondary_axes()
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 15))
        .draw()?;
    let step = (v_max - v_min) / STEPS as f64;
    bar.draw_series((0..STEPS).map(|i| {
        let v0 = v_min + i as f64 * step;
        let color = ViridisRGB::get_color_normalized(v0 + step / 2.0, v_min, v_max);
        Rectangle::new([(0.0, v0), (1.0, v0 + step)], color.filled())
    }))?;
    Ok(())
}

/// `V` on a `GRID × GRID` grid of cell centres over the two ranges, the other observation
/// entries at the goal: row-major `[iy][ix]`, one batched evaluation.
fn grid_values(
    model: &ProxyModel,
    dims: (usize, usize),
    x_range: (f64, f64),
    y_range: (f64, f64),
) -> Vec<f32> {
    let d = model.obs_dim();
    let n = GRID * GRID;
    let mut obs = Vec::with_capacity(n * d);
    for iy in 0..GRID {
        let y = y_range.0 + (iy as f64 + 0.5) / GRID as f64 * (y_range.1 - y_range.0);
        for ix in 0..GRID {
            let x = x_range.0 + (ix as f64 + 0.5) / GRID as f64 * (x_range.1 - x_range.0);
            let start = obs.len();
            obs.extend_from_slice(model.goal());
            obs[start + dims.0] = x as f32;
            obs[start + dims.1] = y as f32;
        }
    }
    let mut values = vec![0.0; n];
    model.values_into(&obs, &mut model.scratch(n), &mut values);
    values
}

/// The range of column `dim` over the expert data and the goal value, padded by [`PAD`] of
/// its span on each side (±1 when the span is 0).
fn expert_range(dataset: &ExpertDataset, dim: usize, goal: f32) -> (f64, f64) {
    let (lo, hi) = dataset
        .observations()
        .chunks_exact(dataset.obs_dim())
        .map(|s| s[dim] as f64)
        .fold((goal as f64, goal as f64), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    padded(lo, hi, PAD)
}

/// `[lo, hi]` widened by `frac` of its span on each side; a zero span becomes `lo ± 1`.
fn padded(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span > 0.0 {
        (lo - frac * span, hi + frac * span)
    } else {
        let half = if lo.abs() > 0.0 { 0.5 * lo.abs() } else { 1.0 };
        (lo - half, hi + half)
    }
}

/// Minimum and maximum of the finite values, `None` when there are none.
fn finite_range(values: &[f32]) -> Option<(f64, f64)> {
    values
        .iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, &v| {
            let v = v as f64;
            Some(acc.map_or((v, v), |(lo, hi): (f64, f64)| (lo.min(v), hi.max(v))))
        })
}

/// A count for an axis label: `950`, `12k`, `1.5M`.
fn format_count(v: f64) -> String {
    let a = v.abs();
    if a >= 1e9 {
        format!("{}G", trim_float(v / 1e9))
    } else if a >= 1e6 {
        format!("{}M", trim_float(v / 1e6))
    } else if a >= 1e3 {
        format!("{}k", trim_float(v / 1e3))
    } else {
        trim_float(v)
    }
}

/// A value for an axis label, with at most three decimals; rounding noise such as
/// `-5.6e-17` (a tick meant to be 0) prints as `0`.
fn format_value(v: f64) -> String {
    let a = v.abs();
    if a < 1e-12 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        trim_float(v)
    }
}

fn trim_float(v: f64) -> String {
    let s = format!("{v:.3}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

fn create_parent(out_png: &Path) -> Result<()> {
    match out_png.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {dir:?}"))
        }
        _ => Ok(()),
    }
}

/// Registers the first usable font of [`FONT_PATHS`] as plotters' `sans-serif`, once per
/// process; later calls return the first call's outcome.
fn ensure_font() -> Result<()> {
    static REGISTERED: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    let paths: Vec<&Path> = FONT_PATHS.iter().map(Path::new).collect();
    match REGISTERED.get_or_init(|| register_first_font(&paths)) {
        Ok(_) => Ok(()),
        Err(message) => bail!("{message}"),
    }
}

/// Reads the first of `paths` that holds a font and registers it as `sans-serif`. The
/// font's bytes are leaked: plotters keeps a `'static` reference, and this runs once.
fn register_first_font(paths: &[&Path]) -> Result<PathBuf, String> {
    let mut tried = Vec::new();
    for path in paths {
        match std::fs::read(path) {
            Ok(bytes) => {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                match register_font(FONT, FontStyle::Normal, bytes) {
                    Ok(()) => return Ok(path.to_path_buf()),
                    Err(_) => tried.push(format!("{path:?} (not a TrueType/OpenType font)")),
                }
            }
            Err(err) => tried.push(format!("{path:?} ({err})")),
        }
    }
    Err(format!(
        "no font for plot text; tried {} (install fonts-dejavu-core)",
        tried.join(", ")
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
    const HEADER: &str = "iteration,env_steps,wall_s,fps,episodes,reward_return,task_return,\
normalized_score,episode_length,pg_loss,v_loss,entropy,approx_kl,clip_frac,explained_var,lr,\
disc_loss,disc_d_expert,disc_d_learner";

    /// Asserts `path` is a PNG of at least `min_bytes`.
    fn assert_png(path: &Path, min_bytes: usize) {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("reading {path:?}: {e}"));
        assert_eq!(bytes[..8], PNG_SIGNATURE, "{path:?} is not a PNG");
        assert!(
            bytes.len() > min_bytes,
            "{path:?} has {} bytes, expected more than {min_bytes}",
            bytes.len()
        );
    }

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

    /// Four-dimensional car-like data: three trajectories spiralling into the goal in
    /// dims 1 and 2, and the quadratic proxy around that goal.
    fn car_like() -> (ProxyModel, ExpertDataset) {
        let goal = vec![0.0, 0.0, 0.0, 0.3];
        let mut obs = Vec::new();
        let lengths = vec![40, 40, 40];
        for (k, &len) in lengths.iter().enumerate() {
            let phase = k as f32 * 2.1;
            for t in 0..len {
                let r = 0.9f32.powi(t as i32);
                let a = phase + 0.25 * t as f32;
                obs.extend_from_slice(&[0.1 * r, 0.5 * r * a.cos(), 1.5 * r * a.sin(), 0.3]);
            }
        }
        let model = ProxyModel::quadratic(goal, vec![1.0, 2.0, 0.7, 1.0], 1.0);
        (model, ExpertDataset::new(obs, 4, lengths).unwrap())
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

    #[test]
    fn landscape_writes_a_png_of_the_quadratic_proxy() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("landscape.png");
        let (model, data) = car_like();
        landscape(&model, &data, (2, 1), ("d_e (m)", "θ_e (rad)"), &png).unwrap();
        assert_png(&png, 20_000);
    }

    #[test]
    fn landscape_rejects_bad_dims_and_widths() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("landscape.png");
        let (model, data) = car_like();
        for dims in [(1, 1), (0, 4)] {
            let message = format!(
                "{:#}",
                landscape(&model, &data, dims, ("a", "b"), &png).unwrap_err()
            );
            assert!(message.contains("dims"), "{message}");
        }
        let narrow = ExpertDataset::new(vec![1.0, 0.0, 0.5, 0.0], 2, vec![2]).unwrap();
        let message = format!(
            "{:#}",
            landscape(&model, &narrow, (0, 1), ("a", "b"), &png).unwrap_err()
        );
        assert!(message.contains("2 observation columns"), "{message}");
        assert!(!png.exists());
    }

    #[test]
    fn font_search_names_every_path_tried() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a.ttf"), dir.path().join("b.ttf"));
        std::fs::write(&b, b"not a font").unwrap();
        let message = register_first_font(&[&a, &b]).unwrap_err();
        assert!(
            message.contains("a.ttf") && message.contains("b.ttf\" (not a TrueType"),
            "{message}"
        );
    }

    #[test]
    fn landscape_dims_pick_named_entries_per_env() {
        use llpm_sim::Env;
        let spec = |name: &str| {
            llpm_sim::AnyEnv::from_config(&llpm_sim::EnvConfig::named(name).unwrap())
                .unwrap()
                .spec()
                .clone()
        };
        assert_eq!(landscape_dims(&spec("car")), Some((2, 1)));
        assert_eq!(landscape_dims(&spec("acrobot")), Some((1, 3)));
        assert_eq!(landscape_dims(&spec("quadrotor")), Some((0, 1)));
    }

    #[test]
    fn axis_labels_are_short() {
        assert_eq!(format_count(950.0), "950");
        assert_eq!(format_count(12_000.0), "12k");
        assert_eq!(format_count(1_500_000.0), "1.5M");
        assert_eq!(format_value(0.25), "0.25");
        assert_eq!(format_value(-0.0), "0");
        assert_eq!(format_value(-5.6e-17), "0");
        assert_eq!(format_value(2e-4), "2.0e-4");
        assert_eq!(format_value(2.5e6), "2.5e6");
    }
}
