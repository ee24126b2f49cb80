//! `llpm report DIR`: the runs under DIR aggregated into DIR/report — `results.csv`,
//! `stats.csv` (intervals and paired comparisons), `report.md` and the figures (PNG and SVG).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::aggregate::{find_runs, ReportError, RunRecord};
use super::figures::{fig1b, fig2, fig3};
use super::markdown::report_md;
use super::results_csv::results_csv;
use super::stats::{stats_csv, stats_md};
use llpm_core::files::write_atomic;

/// What `llpm report DIR` wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// `DIR/report`.
    pub dir: PathBuf,
    /// Run directories found.
    pub runs: usize,
    /// Of those, finished.
    pub finished: usize,
    /// Of those, failed with a degenerate proxy fit.
    pub fit_rejected: usize,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// Aggregates every run under `root` into `root/report`.
///
/// # Errors
/// No runs, an unreadable run file, a figure that cannot be drawn, an output that cannot be
/// written ([`ReportError`] names the file).
pub fn report(root: &Path) -> Result<Written, ReportError> {
    let runs = find_runs(root)?;
    if runs.is_empty() {
        return Err(ReportError::NoRuns(root.to_path_buf()));
    }
    let dir = root.join("report");
    std::fs::create_dir_all(&dir).map_err(super::aggregate::io(&dir))?;
    let mut files = Vec::new();
    let csv = dir.join("results.csv");
    write_atomic(&csv, |w| w.write_all(results_csv(&runs).as_bytes()))?;
    files.push(csv);
    let stats = dir.join("stats.csv");
    write_atomic(&stats, |w| w.write_all(stats_csv(&runs).as_bytes()))?;
    files.push(stats);
    let plot = |path: &str, e: anyhow::Error| ReportError::Plot {
        path: dir.join(path),
        message: format!("{e:#}"),
    };
    let mut figures = Vec::new();
    figures.extend(fig2(&runs, &dir).map_err(|e| plot("fig2_score_vs_trajectories", e))?);
    figures.extend(fig3(&runs, &dir).map_err(|e| plot("fig3_learning_curves", e))?);
    figures.extend(fig1b(&runs, &dir).map_err(|e| plot("fig1b_landscape_*", e))?);
    let names: Vec<String> = figures
        .iter()
        .filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    let (clips_md, clips) = super::clips::clips(&runs, &dir);
    let md = dir.join("report.md");
    write_atomic(&md, |w| {
        w.write_all(report_md(root, &runs, &names).as_bytes())?;
        w.write_all(stats_md(&runs).as_bytes())?;
        w.write_all(certificates_md(&runs).as_bytes())?;
        w.write_all(clips_md.as_bytes())
    })?;
    files.push(md);
    files.extend(figures);
    files.extend(clips);
    Ok(Written {
        dir,
        runs: runs.len(),
        finished: runs.iter().filter(|r| r.status() == "finished").count(),
        fit_rejected: runs.iter().filter(|r| r.status() == "fit-rejected").count(),
        files,
    })
}

/// The section of `report.md` on the runs' stability certificates (`llpm certify`, or
/// `llpm report --certify`): per env and method row, the means over the certified runs.
/// Empty when no run has one.
pub fn certificates_md(runs: &[RunRecord]) -> String {
    let mut rows: Vec<(String, String, Vec<serde_json::Value>)> = Vec::new();
    for run in runs {
        let Some(c) = crate::certify::read_certificate(&run.dir) else {
            continue;
        };
        let label = run.label();
        match rows
            .iter_mut()
            .find(|(e, l, _)| *e == run.env && *l == label)
        {
            Some((_, _, list)) => list.push(c),
            None => rows.push((run.env.clone(), label, vec![c])),
        }
    }
    if rows.is_empty() {
        return String::new();
    }
    let mut out = String::from(
        "\n## Stability certificate (`llpm certify`)\n\nAlong closed-loop rollouts of the trained policy from sampled start states, under the run's own fitted V: the share of steps on which V decreased, the level ℓ* of the largest sub-level set {V ≤ ℓ*} inside which V always decreased (outside the goal neighbourhood, 1% of the median start V), as a fraction of the median start V, and the share of start states inside it. Means over the certified runs.\n\n| env | method | runs | V decreased | ℓ* / median start V | starts inside | ended at the goal |\n|---|---|---|---|---|---|---|\n",
    );
    for (env, label, list) in rows {
        let mean = |f: &dyn Fn(&serde_json::Value) -> Option<f64>| {
            let v: Vec<f64> = list.iter().filter_map(f).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            }
        };
        let num = |c: &serde_json::Value, k: &str| c[k].as_f64();
        let decreased = mean(&|c| num(c, "decrease_fraction"));
        let level = mean(&|c| Some(num(c, "roa_level")? / num(c, "v_start_median")?));
        let inside = mean(&|c| num(c, "starts_inside"));
        let goal = mean(&|c| num(c, "reached_goal"));
        out.push_str(&format!(
            "| {env} | {label} | {} | {:.1}% | {:.3} | {:.0}% | {:.0}% |\n",
            list.len(),
            100.0 * decreased,
            level,
            100.0 * inside,
            100.0 * goal
        ));
    }
    out
}
