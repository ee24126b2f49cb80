//! `llpm report DIR`: the runs under DIR aggregated into DIR/report — `results.csv`,
//! `report.md` and the figures (PNG and SVG).

use std::io::Write;
use std::path::{Path, PathBuf};

use super::aggregate::{find_runs, ReportError};
use super::figures::{fig1b, fig2, fig3};
use super::markdown::{report_md, results_csv};
use crate::files::write_atomic;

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
    let md = dir.join("report.md");
    write_atomic(&md, |w| {
        w.write_all(report_md(root, &runs, &names).as_bytes())
    })?;
    files.push(md);
    files.extend(figures);
    Ok(Written {
        dir,
        runs: runs.len(),
        finished: runs.iter().filter(|r| r.status() == "finished").count(),
        fit_rejected: runs.iter().filter(|r| r.status() == "fit-rejected").count(),
        files,
    })
}
