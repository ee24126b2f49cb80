//! Finding the runs under a directory and grouping them: every run directory with a
//! `summary.json` (finished) or a `failed.txt` and `config.toml` (failed), identified by what
//! its own files say (env, method, variant, trajectories, seed), not by its path.

use llpm_sim::car::DrivingSummary;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use llpm_nn::files::CsvTable;

/// The score a run must reach in `metrics.csv` for the steps-to-threshold table.
pub const THRESHOLD: f64 = 0.85;

/// Why the runs under a directory could not be aggregated or reported.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A directory or file that cannot be read or written.
    #[error("{path:?}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// A run file whose contents are not what a run writes.
    #[error("{path:?}: {message}")]
    Malformed {
        /// The file.
        path: PathBuf,
        /// What is wrong, and what was expected.
        message: String,
    },
    /// A figure that could not be drawn.
    #[error("drawing {path:?}: {message}")]
    Plot {
        /// The figure's file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// An output written atomically.
    #[error(transparent)]
    Write(#[from] llpm_nn::files::AtomicWriteError),
    /// Nothing to report.
    #[error("{0:?}: no run directories (with summary.json or failed.txt) below it")]
    NoRuns(PathBuf),
}

pub(super) fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ReportError + '_ {
    move |source| ReportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunOutcome {
    /// It trained and was evaluated.
    Finished {
        /// Normalized score of the final evaluation.
        normalized_score: f64,
        /// Its mean task return.
        task_return: f64,
        /// Its mean episode length.
        episode_length: f64,
        /// Env steps trained.
        env_steps: u64,
        /// Wall seconds of the training loop.
        train_seconds: f64,
        /// Wall seconds of the whole `llpm train` (expert to summary), where the summary
        /// records them (older builds did not).
        wall_seconds: Option<f64>,
        /// How the car was driven in the final evaluation (car runs of builds that record it).
        driving: Option<DrivingSummary>,
    },
    /// The proxy fit was rejected as degenerate (no policy; counts as score 0).
    FitRejected(String),
    /// Any other failure (not counted in the means).
    Failed(String),
}

/// One run directory.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRecord {
    /// The directory.
    pub dir: PathBuf,
    /// Env name.
    pub env: String,
    /// Method name.
    pub method: String,
    /// `train.variant` of its config.
    pub variant: Option<String>,
    /// Expert trajectories.
    pub trajectories: usize,
    /// Seed.
    pub seed: u64,
    /// How it ended.
    pub outcome: RunOutcome,
    /// It trained on a fit the degeneracy check flagged instead of rejecting it
    /// (`proxy.gate = "flag"`, or llpm-paper's own rule): summary.json's `fit_degenerate`, or
    /// a reason in its `fit.degenerate`.
    pub fit_flagged: bool,
    /// `(env_steps, normalized_score)` of each `metrics.csv` row with a finite score.
    pub curve: Vec<(f64, f64)>,
}

impl RunRecord {
    /// `method` or `method+variant`: the row the run belongs to.
    pub fn label(&self) -> String {
        match &self.variant {
            Some(v) => format!("{}+{v}", self.method),
            None => self.method.clone(),
        }
    }

    /// The score that enters the means: the evaluation's, 0 for a rejected fit, none for
    /// another failure.
    pub fn score(&self) -> Option<f64> {
        match &self.outcome {
            RunOutcome::Finished {
                normalized_score, ..
            } => Some(*normalized_score),
            RunOutcome::FitRejected(_) => Some(0.0),
            RunOutcome::Failed(_) => None,
        }
    }

    /// Env steps at the first `metrics.csv` row whose normalized score reaches `threshold`.
    pub fn steps_to(&self, threshold: f64) -> Option<f64> {
        self.curve
            .iter()
            .find(|(_, s)| *s >= threshold)
            .map(|&(x, _)| x)
    }

    /// `finished`, `fit-rejected` or `failed`.
    pub fn status(&self) -> &'static str {
        match self.outcome {
            RunOutcome::Finished { .. } => "finished",
            RunOutcome::FitRejected(_) => "fit-rejected",
            RunOutcome::Failed(_) => "failed",
        }
    }
}

/// Every run directory below `root` (not below `root/report`, nor inside a run directory),
/// in the order env (as llpm lists them), method row, trajectories, seed.
///
/// # Errors
/// An unreadable directory, or a run whose summary.json, config.toml or metrics.csv is
/// malformed ([`ReportError`] names the file).
pub fn find_runs(root: &Path) -> Result<Vec<RunRecord>, ReportError> {
    let mut dirs = Vec::new();
    collect_run_dirs(root, &root.join("report"), &mut dirs)?;
    let mut runs = Vec::new();
    for dir in dirs {
        if let Some(run) = read_run(&dir)? {
            runs.push(run);
        }
    }
    runs.sort_by(|a, b| {
        (
            env_rank(&a.env),
            method_rank(&a.method),
            &a.variant,
            a.trajectories,
            a.seed,
        )
            .cmp(&(
                env_rank(&b.env),
                method_rank(&b.method),
                &b.variant,
                b.trajectories,
                b.seed,
            ))
    });
    Ok(runs)
}

/// The position of `env` in llpm's list of envs (unknown names last).
pub fn env_rank(env: &str) -> usize {
    llpm_sim::EnvName::ALL
        .iter()
        .position(|e| e.as_str() == env)
        .unwrap_or(usize::MAX)
}

/// The position of `method` in llpm's list of methods (unknown names last).
pub fn method_rank(method: &str) -> usize {
    llpm_proxy::Method::ALL
        .iter()
        .position(|m| m.as_str() == method)
        .unwrap_or(usize::MAX)
}

fn collect_run_dirs(dir: &Path, skip: &Path, out: &mut Vec<PathBuf>) -> Result<(), ReportError> {
    if dir == skip {
        return Ok(());
    }
    if dir.join("summary.json").is_file() || dir.join("failed.txt").is_file() {
        out.push(dir.to_path_buf());
        return Ok(());
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(io(dir))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    entries.sort();
    for entry in entries {
        collect_run_dirs(&entry, skip, out)?;
    }
    Ok(())
}

fn malformed(path: &Path, message: impl Into<String>) -> ReportError {
    ReportError::Malformed {
        path: path.to_path_buf(),
        message: message.into(),
    }
}

/// The run in `dir`, or `None` (with a warning) for a failed run without its config.
fn read_run(dir: &Path) -> Result<Option<RunRecord>, ReportError> {
    let config_path = dir.join("config.toml");
    let config: Option<toml::Table> = match std::fs::read_to_string(&config_path) {
        Ok(text) => Some(
            text.parse()
                .map_err(|e| malformed(&config_path, format!("not TOML: {e}")))?,
        ),
        Err(_) => None,
    };
    let variant = config
        .as_ref()
        .and_then(|c| c.get("train")?.get("variant")?.as_str().map(String::from));
    let summary_path = dir.join("summary.json");
    if summary_path.is_file() {
        let text = std::fs::read_to_string(&summary_path).map_err(io(&summary_path))?;
        let s: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| malformed(&summary_path, format!("not JSON: {e}")))?;
        let field = |path: &[&str]| {
            let mut v = &s;
            for p in path {
                v = &v[*p];
            }
            v.clone()
        };
        let number = |path: &[&str]| {
            field(path).as_f64().ok_or_else(|| {
                malformed(
                    &summary_path,
                    format!(
                        "`{}` is not a number (expected llpm train's summary)",
                        path.join(".")
                    ),
                )
            })
        };
        let text_field = |name: &str| {
            field(&[name]).as_str().map(String::from).ok_or_else(|| {
                malformed(
                    &summary_path,
                    format!("`{name}` is not a string (expected llpm train's summary)"),
                )
            })
        };
        let fit_flagged = field(&["fit_degenerate"]).as_bool() == Some(true)
            || field(&["fit", "degenerate"]).is_string();
        let metrics = dir.join("metrics.csv");
        let curve = if metrics.is_file() {
            read_curve(&metrics)?
        } else {
            Vec::new()
        };
        return Ok(Some(RunRecord {
            dir: dir.to_path_buf(),
            env: text_field("env")?,
            method: text_field("method")?,
            variant,
            trajectories: number(&["trajectories"])? as usize,
            seed: number(&["seed"])? as u64,
            outcome: RunOutcome::Finished {
                normalized_score: number(&["normalized_score"])?,
                task_return: number(&["eval", "task_return", "mean"])?,
                episode_length: number(&["eval", "length", "mean"])?,
                env_steps: number(&["env_steps"])? as u64,
                train_seconds: number(&["train_seconds"])?,
                wall_seconds: field(&["wall_seconds"]).as_f64(),
                driving: match field(&["eval", "driving"]) {
                    serde_json::Value::Null => None,
                    d => {
                        Some(serde_json::from_value(d).map_err(|e| {
                            malformed(&summary_path, format!("`eval.driving`: {e}"))
                        })?)
                    }
                },
            },
            fit_flagged,
            curve,
        }));
    }
    let failed_path = dir.join("failed.txt");
    let reason = std::fs::read_to_string(&failed_path)
        .map_err(io(&failed_path))?
        .trim()
        .to_string();
    let Some(config) = config else {
        tracing::warn!("{dir:?}: failed before it wrote config.toml; left out ({reason})");
        return Ok(None);
    };
    let get = |table: &str, key: &str| {
        let v = if table.is_empty() {
            config.get(key)
        } else {
            config.get(table).and_then(|t| t.get(key))
        };
        v.cloned().ok_or_else(|| {
            malformed(
                &config_path,
                format!(
                    "no `{}` (expected llpm train's resolved config)",
                    [table, key].join(".")
                ),
            )
        })
    };
    let env = get("env", "name")?.as_str().unwrap_or_default().to_string();
    let method = get("train", "method")?
        .as_str()
        .unwrap_or_default()
        .to_string();
    let trajectories = get("train", "trajectories")?.as_integer().unwrap_or(0) as usize;
    let seed = get("", "seed")?.as_integer().unwrap_or(0) as u64;
    let outcome = if reason.contains("fit is degenerate") {
        RunOutcome::FitRejected(reason)
    } else {
        RunOutcome::Failed(reason)
    };
    Ok(Some(RunRecord {
        dir: dir.to_path_buf(),
        env,
        method,
        variant,
        trajectories,
        seed,
        outcome,
        fit_flagged: false,
        curve: Vec::new(),
    }))
}

/// `(env_steps, normalized_score)` of each row of a `metrics.csv` with a finite score.
fn read_curve(path: &Path) -> Result<Vec<(f64, f64)>, ReportError> {
    let table = CsvTable::read(path).map_err(|e| malformed(path, e.to_string()))?;
    let Some(header) = table.header() else {
        return Ok(Vec::new());
    };
    let column = |name: &str| {
        header.cells().position(|h| h == name).ok_or_else(|| {
            malformed(
                path,
                format!("no `{name}` column (expected llpm train's metrics.csv)"),
            )
        })
    };
    let (steps, score) = (column("env_steps")?, column("normalized_score")?);
    let mut curve = Vec::new();
    for row in table.rows() {
        let value = |c: usize| row.get(c).and_then(|v| v.parse::<f64>().ok());
        if let (Some(x), Some(y)) = (value(steps), value(score)) {
            if x.is_finite() && y.is_finite() {
                curve.push((x, y));
            }
        }
    }
    Ok(curve)
}

/// Mean and sample standard deviation (0 for one value).
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let mean = values.iter().sum::<f64>() / n;
    if values.len() < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, var.sqrt())
}

/// The runs of one (env, method row, trajectories).
#[derive(Debug, Clone)]
pub struct Group<'a> {
    /// Env.
    pub env: String,
    /// Method row (`method[+variant]`).
    pub label: String,
    /// Expert trajectories.
    pub trajectories: usize,
    /// Its runs, by seed.
    pub runs: Vec<&'a RunRecord>,
}

impl Group<'_> {
    /// Mean and std of the scores that count (see [`RunRecord::score`]) and how many.
    pub fn score(&self) -> Option<(f64, f64, usize)> {
        let scores: Vec<f64> = self.runs.iter().filter_map(|r| r.score()).collect();
        (!scores.is_empty()).then(|| {
            let (m, s) = mean_std(&scores);
            (m, s, scores.len())
        })
    }

    /// Runs whose fit was rejected.
    pub fn fit_rejected(&self) -> usize {
        self.runs
            .iter()
            .filter(|r| matches!(r.outcome, RunOutcome::FitRejected(_)))
            .count()
    }

    /// Runs that trained on a fit the degeneracy check flagged.
    pub fn fit_flagged(&self) -> usize {
        self.runs.iter().filter(|r| r.fit_flagged).count()
    }

    /// Runs that failed otherwise.
    pub fn failed(&self) -> usize {
        self.runs
            .iter()
            .filter(|r| matches!(r.outcome, RunOutcome::Failed(_)))
            .count()
    }
}

/// The distinct `names`, in the order they first appear (envs, rows of a table).
pub fn first_seen<'a>(names: impl IntoIterator<Item = &'a str>) -> Vec<&'a str> {
    let mut seen: Vec<&str> = Vec::new();
    for name in names {
        if !seen.contains(&name) {
            seen.push(name);
        }
    }
    seen
}

/// The runs grouped by (env, method row, trajectories), in [`find_runs`]'s order.
pub fn groups(runs: &[RunRecord]) -> Vec<Group<'_>> {
    type Key = (usize, String, usize, String, usize);
    let mut map: BTreeMap<Key, Group<'_>> = BTreeMap::new();
    for r in runs {
        let key = (
            env_rank(&r.env),
            r.env.clone(),
            method_rank(&r.method),
            r.label(),
            r.trajectories,
        );
        map.entry(key)
            .or_insert_with(|| Group {
                env: r.env.clone(),
                label: r.label(),
                trajectories: r.trajectories,
                runs: Vec::new(),
            })
            .runs
            .push(r);
    }
    map.into_values().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_sample_std() {
        assert_eq!(mean_std(&[1.0]), (1.0, 0.0));
        let (m, s) = mean_std(&[1.0, 3.0]);
        assert_eq!(m, 2.0);
        assert!((s - 2f64.sqrt()).abs() < 1e-12);
    }
}
