//! The landscape of a fitted proxy: V over two observation entries as a heat map with the
//! expert trajectories on top.

use std::path::Path;

use anyhow::{ensure, Context, Result};
use llpm_proxy::{ExpertDataset, ProxyModel};
use llpm_sim::EnvSpec;
use plotters::prelude::*;

use super::draw::{
    create_parent, ensure_font, finite_range, format_value, padded, FONT, TRAJ_COLOR,
};

/// Landscape image size in pixels (heat map and colour bar).
const LANDSCAPE_SIZE: (u32, u32) = (1000, 820);
/// Landscape grid cells per axis; V is evaluated once per cell, in one batch.
const GRID: usize = 120;
/// Padding of the landscape's range on each side, as a fraction of the expert data's span.
const PAD: f64 = 0.2;
/// Decades of V the colours span below the largest V on the map.
const DECADES: f64 = 4.0;

/// Colours V on a log scale, as the reward `g(V) = −log(V + ε)` sees it: on a linear one the
/// large values far from the goal set the colours and every slope near the goal looks flat.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LogColours {
    lo: f64,
    hi: f64,
}

impl LogColours {
    /// The scale of values in `[v_min, v_max]`: `DECADES` decades up to `v_max` (or from
    /// `v_min` when it is positive and closer), for any `v_max`.
    fn new(v_min: f64, v_max: f64) -> Self {
        let hi = if v_max.is_finite() && v_max > 0.0 {
            v_max
        } else {
            1.0
        };
        let floor = hi * 10f64.powf(-DECADES);
        let lo = if v_min > floor && v_min < hi {
            v_min
        } else {
            floor
        };
        Self { lo, hi }
    }

    /// Where `v` sits on the scale, 0 at `lo` (and below) to 1 at `hi`.
    fn position(&self, v: f64) -> f64 {
        let (a, b) = (self.lo.log10(), self.hi.log10());
        ((v.max(self.lo).log10() - a) / (b - a)).clamp(0.0, 1.0)
    }

    fn colour(&self, v: f64) -> RGBColor {
        ViridisRGB::get_color_normalized(self.position(v), 0.0, 1.0)
    }
}

/// Draws a heat map of `V` over observation dimensions `dims` (the others fixed at the goal
/// `model.goal()`), over the expert data's range in those dimensions padded by 20%, with a
/// log-scaled colour bar (4 decades up to the largest V), the expert trajectories on top as polylines (a dot at each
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
    check_dims(model, dataset, dims)?;
    ensure_font()?;
    create_parent(out_png)?;
    let root = BitMapBackend::new(out_png, LANDSCAPE_SIZE).into_drawing_area();
    draw_landscape(&root, model, dataset, dims, names)?;
    root.present()
        .with_context(|| format!("writing {out_png:?}"))?;
    Ok(())
}

/// [`landscape`]'s picture as an SVG document (the checks are the same).
///
/// # Errors
/// As [`landscape`], but for writing.
pub fn landscape_svg(
    model: &ProxyModel,
    dataset: &ExpertDataset,
    dims: (usize, usize),
    names: (&str, &str),
) -> Result<String> {
    check_dims(model, dataset, dims)?;
    ensure_font()?;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, LANDSCAPE_SIZE).into_drawing_area();
        draw_landscape(&root, model, dataset, dims, names)?;
        root.present().context("drawing the SVG landscape")?;
    }
    Ok(svg)
}

fn check_dims(model: &ProxyModel, dataset: &ExpertDataset, dims: (usize, usize)) -> Result<()> {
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
    Ok(())
}

/// Draws the landscape (heat map, trajectories, goal, colour bar) on `root`.
fn draw_landscape<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    model: &ProxyModel,
    dataset: &ExpertDataset,
    dims: (usize, usize),
    names: (&str, &str),
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    let d = model.obs_dim();
    let goal = model.goal();
    let x_range = expert_range(dataset, dims.0, goal[dims.0]);
    let y_range = expert_range(dataset, dims.1, goal[dims.1]);
    let values = grid_values(model, dims, x_range, y_range);
    let (v_min, v_max) = finite_range(&values).unwrap_or((0.0, 1.0));
    let scale = LogColours::new(v_min, v_max);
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
            scale.colour(v as f64)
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

    draw_colour_bar(&bar_area, scale)?;
    Ok(())
}

/// [`landscape`] over the two observation entries the env's spec names for pictures
/// (`EnvSpec::landscape_dims`), labelled with their names.
pub fn landscape_of_env(
    model: &ProxyModel,
    dataset: &ExpertDataset,
    spec: &EnvSpec,
    out_png: &Path,
) -> Result<()> {
    ensure!(
        spec.obs_dim() >= 2,
        "a landscape needs two observation entries, {} has {}",
        spec.name,
        spec.obs_dim()
    );
    landscape(
        model,
        dataset,
        spec.landscape_dims,
        spec.landscape_names(),
        out_png,
    )
}

/// A vertical colour bar of `scale`, from its low end (bottom) to its high end (top) on a
/// log axis, labelled `V`.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    scale: LogColours,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    const STEPS: usize = 200;
    let mut bar = ChartBuilder::on(area)
        .margin_top(5)
        .margin_bottom(70)
        .margin_left(10)
        .caption("V (log)", (FONT, 22))
        .right_y_label_area_size(80)
        .build_cartesian_2d(0.0..1.0, (scale.lo..scale.hi).log_scale())?
        .set_secondary_coord(0.0..1.0, (scale.lo..scale.hi).log_scale());
    bar.configure_mesh().disable_mesh().disable_axes().draw()?;
    bar.configure_secondary_axes()
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 15))
        .draw()?;
    let ratio = (scale.hi / scale.lo).powf(1.0 / STEPS as f64);
    bar.draw_series((0..STEPS).map(|i| {
        let v0 = scale.lo * ratio.powi(i as i32);
        let color = scale.colour(v0 * ratio.sqrt());
        Rectangle::new([(0.0, v0), (1.0, v0 * ratio)], color.filled())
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

#[cfg(test)]
mod tests {
    use super::super::draw::tests::assert_png;
    use super::*;

    #[test]
    fn colours_follow_log_v_over_four_decades_below_the_largest() {
        let s = LogColours::new(0.0, 10.0);
        assert_eq!((s.lo, s.hi), (1e-3, 10.0));
        // A lean where V is 0.0066 against 0.0002 near the goal: a quarter of the scale
        // apart, where a linear scale to 10 would put them 0.06% apart.
        assert!((s.position(0.0066) - s.position(0.0002) - 0.25).abs() < 0.2);
        assert!(s.position(0.0066) - s.position(0.0002) > 0.2);
        assert_eq!(s.position(0.0), 0.0);
        assert_eq!(s.position(10.0), 1.0);
        assert!((s.position(0.1) - 0.5).abs() < 1e-12);
        // A positive minimum within four decades starts the scale; no range still draws.
        assert_eq!(LogColours::new(0.5, 8.0).lo, 0.5);
        assert_eq!(
            LogColours::new(-1.0, -0.5),
            LogColours { lo: 1e-4, hi: 1.0 }
        );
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
    fn landscape_writes_a_png_of_the_quadratic_proxy() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("landscape.png");
        let (model, data) = car_like();
        landscape(&model, &data, (2, 1), ("d_e (m)", "θ_e (rad)"), &png).unwrap();
        assert_png(&png, 20_000);
        // Decoded: a heat map of many shades, with the expert trajectories drawn over it.
        let decoder = png::Decoder::new(std::fs::File::open(&png).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut pixels = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut pixels).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb, "{info:?}");
        let rgb: Vec<[u8; 3]> = pixels[..info.buffer_size()]
            .chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect();
        let shades: std::collections::HashSet<[u8; 3]> = rgb.iter().copied().collect();
        assert!(shades.len() > 100, "{} colours: no heat map", shades.len());
        // The trajectories are red over a viridis map, which has no red in it.
        let red = rgb
            .iter()
            .filter(|p| p[0] > 200 && p[1] < 140 && p[2] < 140)
            .count();
        assert!(
            red > 200,
            "{red} red pixels: the expert trajectories are not drawn"
        );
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
}
