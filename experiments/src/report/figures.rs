//! The experiment report's figures, each as PNG and SVG: Fig. 2 (normalized score against
//! the number of expert trajectories) of the methods and of llpm's ablations, Fig. 3
//! (learning curves), Fig. 1(b) (the fitted V of one llpm run per env with its experts).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::aggregate::{first_seen, groups, mean_std, Group, RunOutcome, RunRecord};
use super::method_color;
use llpm_core::files::write_atomic;
use llpm_core::plots::draw::{ensure_font, format_count, format_value, padded, FONT};
use llpm_core::plots::{landscape, landscape_svg};

/// One panel's size in pixels.
const PANEL: (u32, u32) = (560, 440);
/// A figure is at least this wide, so that its title fits.
const MIN_WIDTH: u32 = 900;

/// Draws one figure with `draw` on a PNG (`stem.png`) and an SVG (`stem.svg`) backend, each
/// written atomically (a temporary file renamed into place), and returns both paths.
macro_rules! png_and_svg {
    ($stem:expr, $size:expr, $draw:expr) => {{
        let stem: &Path = $stem;
        let png = stem.with_extension("png");
        let tmp = stem.with_file_name(format!(
            ".{}.tmp.png",
            stem.file_name()
                .map_or("figure".into(), |n| n.to_string_lossy())
        ));
        {
            let root = BitMapBackend::new(&tmp, $size).into_drawing_area();
            $draw(&root)?;
            root.present().with_context(|| format!("writing {tmp:?}"))?;
        }
        std::fs::File::open(&tmp)
            .and_then(|f| f.sync_all())
            .with_context(|| format!("syncing {tmp:?}"))?;
        std::fs::rename(&tmp, &png).with_context(|| format!("renaming {tmp:?} to {png:?}"))?;
        let mut text = String::new();
        {
            let root = SVGBackend::with_string(&mut text, $size).into_drawing_area();
            $draw(&root)?;
            root.present().context("drawing the SVG")?;
        }
        let svg = stem.with_extension("svg");
        write_atomic(&svg, |w| std::io::Write::write_all(w, text.as_bytes()))?;
        Ok::<Vec<PathBuf>, anyhow::Error>(vec![png, svg])
    }};
}

/// The envs of `runs` in order, with their groups.
fn by_env<'a>(all: &'a [Group<'a>]) -> Vec<(String, Vec<&'a Group<'a>>)> {
    let mut out: Vec<(String, Vec<&Group<'_>>)> = Vec::new();
    for g in all {
        match out.iter_mut().find(|(e, _)| *e == g.env) {
            Some((_, list)) => list.push(g),
            None => out.push((g.env.clone(), vec![g])),
        }
    }
    out
}

/// Method rows in their first-seen order.
fn labels_of(groups: &[&Group<'_>]) -> Vec<String> {
    let mut labels: Vec<String> = Vec::new();
    for g in groups {
        if !labels.contains(&g.label) {
            labels.push(g.label.clone());
        }
    }
    labels
}

/// Panels in a grid of at most 3 columns: `(rows, cols)` and the figure's size in pixels.
fn layout(n: usize) -> ((usize, usize), (u32, u32)) {
    let cols = n.clamp(1, 3);
    let rows = n.div_ceil(cols).max(1);
    let size = (
        (PANEL.0 * cols as u32).max(MIN_WIDTH),
        PANEL.1 * rows as u32 + 40,
    );
    ((rows, cols), size)
}

/// Which method rows a figure draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Rows {
    /// The methods as they ship (no variant); every row where no run is one.
    Methods,
    /// llpm and its variants (the ablations); none where llpm has no variant.
    LlpmAblations,
}

/// The groups of `runs` a figure of `rows` draws.
fn select(runs: &[RunRecord], rows: Rows) -> Vec<Group<'_>> {
    let variant = |g: &Group<'_>| g.runs.first().and_then(|r| r.variant.as_deref()).is_some();
    let all = groups(runs);
    match rows {
        Rows::Methods if all.iter().any(|g| !variant(g)) => {
            all.into_iter().filter(|g| !variant(g)).collect()
        }
        Rows::Methods => all,
        Rows::LlpmAblations => {
            let llpm = |g: &Group<'_>| g.runs.first().is_some_and(|r| r.method == "llpm");
            if !all.iter().any(|g| llpm(g) && variant(g)) {
                return Vec::new();
            }
            all.into_iter().filter(llpm).collect()
        }
    }
}

/// Colours of the ablation figure's rows: llpm black, then its variants, all distinct.
fn ablation_color(i: usize) -> RGBColor {
    const COLORS: [RGBColor; 12] = [
        RGBColor(0, 0, 0),
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
        RGBColor(23, 190, 207),
        RGBColor(174, 199, 232),
    ];
    COLORS[i % COLORS.len()]
}

/// Fig. 2: per env a panel of normalized score (mean ± std over seeds) against the number of
/// expert trajectories, a line per method row: the methods (rows without a variant) in
/// `dir/fig2_score_vs_trajectories.{png,svg}` and, where the runs hold llpm variants, llpm
/// with each of them in `dir/fig2_ablations.{png,svg}`.
///
/// # Errors
/// No font, or a file that cannot be written.
pub fn fig2(runs: &[RunRecord], dir: &Path) -> Result<Vec<PathBuf>> {
    ensure_font()?;
    let mut written = Vec::new();
    for (rows, stem, title, color) in [
        (
            Rows::Methods,
            "fig2_score_vs_trajectories",
            "Fig. 2: normalized score vs. expert trajectories (mean ± std over seeds)",
            method_color as fn(usize) -> RGBColor,
        ),
        (
            Rows::LlpmAblations,
            "fig2_ablations",
            "llpm's ablations: normalized score vs. expert trajectories (mean ± std over seeds)",
            ablation_color,
        ),
    ] {
        let all = select(runs, rows);
        if all.is_empty() {
            continue;
        }
        let envs = by_env(&all);
        let ((rows, cols), size) = layout(envs.len());
        let all_labels = labels_of(&all.iter().collect::<Vec<_>>());
        let figure = Fig2 {
            title,
            color,
            all_labels: &all_labels,
            rows,
            cols,
        };
        written.extend(png_and_svg!(&dir.join(stem), size, |root| fig2_on(
            root, &envs, &figure
        ))?);
    }
    Ok(written)
}

/// What one Fig. 2 draws besides its panels.
struct Fig2<'a> {
    title: &'a str,
    color: fn(usize) -> RGBColor,
    all_labels: &'a [String],
    rows: usize,
    cols: usize,
}

/// A panel of the figures whose y axis is the normalized score.
type ScoreChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A score panel in `area`: its caption, the x range and axis, the y range.
fn score_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: &str,
    x: (f64, f64),
    y: (f64, f64),
    x_desc: &str,
    x_label: &dyn Fn(f64) -> String,
) -> Result<ScoreChart<'a, DB>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 20))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(x.0..x.1, y.0..y.1)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("normalized score")
        .x_label_formatter(&|v| x_label(*v))
        .y_label_formatter(&|v| format_value(*v))
        .label_style((FONT, 13))
        .axis_desc_style((FONT, 15))
        .draw()?;
    Ok(chart)
}

/// The legend of a score panel, lower right.
fn legend<'a, DB: DrawingBackend + 'a>(chart: &mut ScoreChart<'a, DB>) -> Result<()>
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    Ok(())
}

fn fig2_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    envs: &[(String, Vec<&Group<'_>>)],
    figure: &Fig2<'_>,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(figure.title, (FONT, 22))?;
    let panels = root.split_evenly((figure.rows, figure.cols));
    for ((env, groups), area) in envs.iter().zip(panels.iter()) {
        let ks: Vec<f64> = groups.iter().map(|g| g.trajectories as f64).collect();
        let (k_lo, k_hi) = ks
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &k| {
                (a.min(k), b.max(k))
            });
        let x = padded(k_lo, k_hi, 0.08);
        let (mut y_lo, mut y_hi) = (0.0f64, 1.05f64);
        for g in groups {
            if let Some((m, s, _)) = g.score() {
                y_lo = y_lo.min(m - s);
                y_hi = y_hi.max(m + s);
            }
        }
        let y = padded(y_lo, y_hi, 0.05);
        let mut chart = score_panel(area, env, x, y, "expert trajectories", &format_value)?;
        for label in labels_of(groups) {
            let position = figure.all_labels.iter().position(|l| *l == label);
            let color = (figure.color)(position.unwrap_or(0));
            let mut points: Vec<(f64, f64, f64)> = groups
                .iter()
                .filter(|g| g.label == label)
                .filter_map(|g| g.score().map(|(m, s, _)| (g.trajectories as f64, m, s)))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            let style = color.stroke_width(2);
            chart
                .draw_series(LineSeries::new(points.iter().map(|p| (p.0, p.1)), style))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
            chart.draw_series(
                points.iter().map(|&(k, m, s)| {
                    ErrorBar::new_vertical(k, m - s, m, m + s, color.filled(), 8)
                }),
            )?;
        }
        legend(&mut chart)?;
    }
    Ok(())
}

/// `(env_steps, mean, std)` of a learning curve over seeds.
type CurvePoint = (f64, f64, f64);

/// Mean and std over the seeds' curves, aligned by env steps: at every env-step count any
/// seed's curve has a point at, each seed counts with its latest point at or before it (an
/// iteration in which no episode ended has no score in metrics.csv, so its seed's last one
/// holds); a seed without a point yet is left out. `(env_steps, mean, std)`.
fn mean_curve(curves: &[&[(f64, f64)]]) -> Vec<CurvePoint> {
    let mut xs: Vec<f64> = curves.iter().flat_map(|c| c.iter().map(|p| p.0)).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut next = vec![0usize; curves.len()];
    let mut at = Vec::with_capacity(curves.len());
    xs.into_iter()
        .map(|x| {
            at.clear();
            for (c, i) in curves.iter().zip(next.iter_mut()) {
                while *i < c.len() && c[*i].0 <= x {
                    *i += 1;
                }
                if *i > 0 {
                    at.push(c[*i - 1].1);
                }
            }
            let (m, s) = mean_std(&at);
            (x, m, s)
        })
        .collect()
}

/// Fig. 3: per env a panel of learning curves (the training episodes' normalized score of
/// metrics.csv against env steps, mean and ± std band over seeds) of each method (rows
/// without a variant, where there are any) at the env's largest trajectory count. Writes `dir/fig3_learning_curves.{png,svg}`.
///
/// # Errors
/// No font, or a file that cannot be written.
pub fn fig3(runs: &[RunRecord], dir: &Path) -> Result<Vec<PathBuf>> {
    ensure_font()?;
    let all = select(runs, Rows::Methods);
    let envs = by_env(&all);
    let ((rows, cols), size) = layout(envs.len());
    let all_labels = labels_of(&all.iter().collect::<Vec<_>>());
    png_and_svg!(&dir.join("fig3_learning_curves"), size, |root| fig3_on(
        root,
        &envs,
        &all_labels,
        rows,
        cols
    ))
}

fn fig3_on<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    envs: &[(String, Vec<&Group<'_>>)],
    all_labels: &[String],
    rows: usize,
    cols: usize,
) -> Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let root = root.titled(
        "Fig. 3: learning curves (training episodes, mean and ± std over seeds)",
        (FONT, 22),
    )?;
    let panels = root.split_evenly((rows, cols));
    for ((env, groups), area) in envs.iter().zip(panels.iter()) {
        let k = groups.iter().map(|g| g.trajectories).max().unwrap_or(0);
        let curves: Vec<(String, Vec<CurvePoint>)> = groups
            .iter()
            .filter(|g| g.trajectories == k)
            .map(|g| {
                let seeds: Vec<&[(f64, f64)]> = g.runs.iter().map(|r| &r.curve[..]).collect();
                (g.label.clone(), mean_curve(&seeds))
            })
            .filter(|(_, c)| !c.is_empty())
            .collect();
        let (mut x_hi, mut y_lo, mut y_hi) = (1.0f64, 0.0f64, 1.05f64);
        for (_, c) in &curves {
            for &(x, m, s) in c {
                x_hi = x_hi.max(x);
                y_lo = y_lo.min(m - s);
                y_hi = y_hi.max(m + s);
            }
        }
        let y = padded(y_lo, y_hi, 0.05);
        let caption = format!("{env} (k = {k})");
        let x = (0.0, x_hi * 1.02);
        let mut chart = score_panel(area, &caption, x, y, "env steps", &format_count)?;
        for (label, curve) in &curves {
            let color = method_color(all_labels.iter().position(|l| l == label).unwrap_or(0));
            let band: Vec<(f64, f64)> = curve
                .iter()
                .map(|&(x, m, s)| (x, m + s))
                .chain(curve.iter().rev().map(|&(x, m, s)| (x, m - s)))
                .collect();
            chart.draw_series(std::iter::once(Polygon::new(
                band,
                color.mix(0.18).filled(),
            )))?;
            let style = color.stroke_width(2);
            chart
                .draw_series(LineSeries::new(
                    curve.iter().map(|&(x, m, _)| (x, m)),
                    style,
                ))?
                .label(label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], style));
        }
        legend(&mut chart)?;
    }
    Ok(())
}

/// Fig. 1(b): for each env, the fitted V of one finished plain `llpm` run (largest trajectory
/// count, lowest seed) over the env's two picture dimensions with its expert trajectories on
/// top. Writes `dir/fig1b_landscape_ENV.{png,svg}`; envs without such a run are skipped.
///
/// # Errors
/// A run whose proxy, expert data or config cannot be read; a file that cannot be written.
pub fn fig1b(runs: &[RunRecord], dir: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for env in first_seen(runs.iter().map(|r| r.env.as_str())) {
        let pick = runs
            .iter()
            .filter(|r| {
                r.env == env
                    && r.label() == "llpm"
                    && matches!(r.outcome, RunOutcome::Finished { .. })
                    && r.dir.join("proxy.safetensors").is_file()
            })
            .min_by_key(|r| (std::cmp::Reverse(r.trajectories), r.seed));
        let Some(run) = pick else { continue };
        written.extend(fig1b_of(run, &dir.join(format!("fig1b_landscape_{env}")))?);
    }
    Ok(written)
}

fn fig1b_of(run: &RunRecord, stem: &Path) -> Result<Vec<PathBuf>> {
    let config: llpm_core::config::RunConfig =
        llpm_core::config::load(Some(&run.dir.join("config.toml")), &[])?;
    let env = llpm_sim::AnyEnv::from_config(&config.env).context("building the run's env")?;
    let spec = llpm_sim::Env::spec(&env).clone();
    let proxy_path = run.dir.join("proxy.safetensors");
    let file = llpm_nn::TensorFile::open(&proxy_path)
        .with_context(|| format!("reading {proxy_path:?}"))?;
    let llpm_proxy::RewardModel::Proxy(proxy) = llpm_proxy::RewardModel::read_from(&file)
        .with_context(|| format!("reading {proxy_path:?}"))?
    else {
        anyhow::bail!("{proxy_path:?} holds no proxy V");
    };
    let expert = run.dir.join("expert/observations.npz");
    let dataset =
        llpm_proxy::ExpertDataset::read(&expert).with_context(|| format!("reading {expert:?}"))?;
    let dims = spec.landscape_dims;
    let names = spec.landscape_names();
    let png = stem.with_extension("png");
    let tmp = stem.with_file_name(format!(
        ".{}.tmp.png",
        stem.file_name()
            .map_or("figure".into(), |n| n.to_string_lossy())
    ));
    landscape(&proxy.model, &dataset, dims, names, &tmp)?;
    std::fs::File::open(&tmp)
        .and_then(|f| f.sync_all())
        .with_context(|| format!("syncing {tmp:?}"))?;
    std::fs::rename(&tmp, &png).with_context(|| format!("renaming {tmp:?} to {png:?}"))?;
    let text = landscape_svg(&proxy.model, &dataset, dims, names)?;
    let svg = stem.with_extension("svg");
    write_atomic(&svg, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    Ok(vec![png, svg])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curves_are_averaged_at_equal_env_steps_holding_a_seeds_last_score() {
        // Seed b has no score at 2 and 4 (no episode ended there): its 0 at 1 and 3 holds.
        let a = [(1.0, 1.0), (2.0, 1.0), (3.0, 1.0), (4.0, 1.0)];
        let b = [(1.0, 0.0), (3.0, 0.0)];
        let c = [(2.0, 0.5)]; // starts late: left out at 1
        let mean = mean_curve(&[&a, &b, &c]);
        let xs: Vec<f64> = mean.iter().map(|p| p.0).collect();
        assert_eq!(xs, [1.0, 2.0, 3.0, 4.0]);
        let ms: Vec<f64> = mean.iter().map(|p| p.1).collect();
        assert_eq!(ms, [0.5, 0.5, 0.5, 0.5]);
        assert_eq!(mean[0].2, (0.5f64).sqrt());
        assert!(mean_curve(&[]).is_empty());
    }

    fn record(method: &str, variant: Option<&str>) -> RunRecord {
        RunRecord {
            dir: PathBuf::new(),
            env: "car".into(),
            method: method.into(),
            variant: variant.map(String::from),
            trajectories: 2,
            seed: 100,
            outcome: RunOutcome::Failed("x".into()),
            fit_flagged: false,
            curve: Vec::new(),
        }
    }

    #[test]
    fn the_method_figures_leave_variants_to_the_ablation_figure() {
        let labels = |runs: &[RunRecord], rows| -> Vec<String> {
            select(runs, rows).iter().map(|g| g.label.clone()).collect()
        };
        let runs = [
            record("llpm", None),
            record("llpm", Some("no-prior")),
            record("gaifo", None),
            record("gaifo", Some("meaning")),
        ];
        assert_eq!(labels(&runs, Rows::Methods), ["llpm", "gaifo"]);
        assert_eq!(
            labels(&runs, Rows::LlpmAblations),
            ["llpm", "llpm+no-prior"]
        );
        // Without llpm variants no ablation figure; with only variants the methods' figure
        // draws them.
        assert!(labels(&runs[..1], Rows::LlpmAblations).is_empty());
        let variants = [record("llpm", Some("a")), record("gaifo", Some("b"))];
        assert_eq!(labels(&variants, Rows::Methods), ["llpm+a", "gaifo+b"]);
    }
}
