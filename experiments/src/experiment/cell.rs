//! One cell of a grid: (env, method, variant, trajectories, seed), its run directory, the
//! `llpm train` arguments that run it, and the state its directory is in.

use std::path::{Path, PathBuf};

use llpm_proxy::Method;
use llpm_sim::EnvName;

use llpm_core::config::{load_run_config, RunConfig};
use llpm_core::train::checkpoint_path;

/// `failed.txt`: written into a cell's directory when its run failed, with the reason.
pub const FAILED_FILE: &str = "failed.txt";
/// The cell's `llpm train` stdout, appended to by every attempt.
pub const STDOUT_FILE: &str = "stdout.txt";
/// The cell's `llpm train` stderr, appended to by every attempt.
pub const STDERR_FILE: &str = "stderr.txt";

/// One training run of a grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Cell {
    /// Env.
    pub env: EnvName,
    /// Method.
    pub method: Method,
    /// The variant (`[variants.NAME]`), if the cell belongs to one.
    pub variant: Option<String>,
    /// Expert trajectories.
    pub trajectories: usize,
    /// Run seed.
    pub seed: u64,
    /// Env steps.
    pub steps: usize,
    /// `--set` overrides, in order (the grid's, the variant's, `train.variant`).
    pub set: Vec<String>,
    /// The config file the run starts from (`--config`), instead of the env's shipped one.
    pub config: Option<PathBuf>,
    /// `OUT/ENV/METHOD[+VARIANT]/k{K}/seed{S}`.
    pub dir: PathBuf,
}

/// What a cell's directory holds.
#[derive(Debug, Clone, PartialEq)]
pub enum CellState {
    /// Nothing of a run (or a run that never reached its first checkpoint): start it.
    Fresh,
    /// An interrupted run of this cell with a checkpoint: `llpm train --resume`.
    Resumable,
    /// A finished run of this cell (`summary.json`, the same config): skip it.
    Finished,
    /// A failed run (`failed.txt`, holding the reason).
    Failed(String),
    /// The directory holds a run of another config: never overwritten.
    Conflict(String),
}

impl Cell {
    /// The cell and its directory under `out`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        out: &Path,
        env: EnvName,
        method: Method,
        variant: Option<String>,
        trajectories: usize,
        seed: u64,
        steps: usize,
        set: Vec<String>,
    ) -> Self {
        let row = match &variant {
            Some(v) => format!("{}+{v}", method.as_str()),
            None => method.as_str().to_string(),
        };
        let dir = out
            .join(env.as_str())
            .join(row)
            .join(format!("k{trajectories}"))
            .join(format!("seed{seed}"));
        Self {
            env,
            method,
            variant,
            trajectories,
            seed,
            steps,
            set,
            config: None,
            dir,
        }
    }

    /// The same cell, started from the config file `config` instead of the shipped one.
    pub fn with_config(mut self, config: Option<PathBuf>) -> Self {
        self.config = config;
        self
    }

    /// `env/method[+variant] k=K seed S`, for logs.
    pub fn label(&self) -> String {
        let variant = self
            .variant
            .as_ref()
            .map_or(String::new(), |v| format!("+{v}"));
        format!(
            "{}/{}{variant} k={} seed {}",
            self.env.as_str(),
            self.method.as_str(),
            self.trajectories,
            self.seed
        )
    }

    /// The arguments after `llpm` that run the cell from scratch.
    pub fn train_args(&self) -> Vec<String> {
        let mut args: Vec<String> = [
            "train",
            "--env",
            self.env.as_str(),
            "--method",
            self.method.as_str(),
            "--trajectories",
            &self.trajectories.to_string(),
            "--seed",
            &self.seed.to_string(),
            "--steps",
            &self.steps.to_string(),
            "--run-dir",
            &self.dir.display().to_string(),
        ]
        .map(String::from)
        .to_vec();
        if let Some(config) = &self.config {
            args.push("--config".into());
            args.push(config.display().to_string());
        }
        for s in &self.set {
            args.push("--set".into());
            args.push(s.clone());
        }
        args
    }

    /// The arguments after `llpm` that continue the cell's interrupted run.
    pub fn resume_args(&self) -> Vec<String> {
        vec![
            "train".into(),
            "--resume".into(),
            self.dir.display().to_string(),
        ]
    }

    /// The run config `llpm train` resolves from [`Cell::train_args`] (the same overrides in
    /// the same order).
    ///
    /// # Errors
    /// If the overrides do not make a valid config.
    pub fn expected_config(&self) -> anyhow::Result<RunConfig> {
        let mut sets = vec![
            format!("train.method={}", self.method.as_str()),
            format!("train.trajectories={}", self.trajectories),
            format!("train.total_steps={}", self.steps),
            format!("seed={}", self.seed),
        ];
        sets.extend(self.set.iter().cloned());
        load_run_config(Some(self.env.as_str()), self.config.as_deref(), &sets)
    }

    /// What the cell's directory holds now.
    pub fn state(&self) -> CellState {
        let config_file = self.dir.join("config.toml");
        if !config_file.exists() {
            return CellState::Fresh;
        }
        if let Some(difference) = self.config_difference(&config_file) {
            return CellState::Conflict(format!(
                "{config_file:?} is another run's config ({difference}); move the directory away or choose another --out"
            ));
        }
        if self.dir.join("summary.json").exists() {
            return CellState::Finished;
        }
        if let Ok(reason) = std::fs::read_to_string(self.dir.join(FAILED_FILE)) {
            return CellState::Failed(reason.trim().to_string());
        }
        if checkpoint_path(&self.dir).exists() {
            CellState::Resumable
        } else {
            CellState::Fresh
        }
    }

    /// `None` when `config_file` holds the cell's config, else the first key that differs.
    fn config_difference(&self, config_file: &Path) -> Option<String> {
        let expected = match self.expected_config() {
            Ok(c) => c,
            Err(e) => return Some(format!("the cell's config is invalid: {e:#}")),
        };
        let found: RunConfig = match llpm_core::config::load(Some(config_file), &[]) {
            Ok(c) => c,
            Err(e) => return Some(format!("unreadable: {e:#}")),
        };
        // Compared as written: fields a config file never carries ([car]) drop out.
        let table = |c: &RunConfig| -> toml::Table {
            toml::to_string(c)
                .ok()
                .and_then(|t| t.parse().ok())
                .unwrap_or_default()
        };
        first_difference(&table(&expected), &table(&found), "")
    }
}

/// The first key (dotted path) whose value differs between `a` (expected) and `b` (found).
fn first_difference(a: &toml::Table, b: &toml::Table, prefix: &str) -> Option<String> {
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for key in keys {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match (a.get(key), b.get(key)) {
            (Some(toml::Value::Table(x)), Some(toml::Value::Table(y))) => {
                if let Some(d) = first_difference(x, y, &path) {
                    return Some(d);
                }
            }
            (x, y) if x != y => {
                let show = |v: Option<&toml::Value>| v.map_or("absent".into(), |v| v.to_string());
                return Some(format!(
                    "`{path}` is {} there, the grid asks for {}",
                    show(y),
                    show(x)
                ));
            }
            _ => {}
        }
    }
    None
}

/// `word` quoted for a POSIX shell where it needs to be.
pub fn shell_quote(word: &str) -> String {
    let plain = !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "_-./=:,+@%".contains(c));
    if plain {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', "'\\''"))
    }
}

/// `program args...` as one shell line.
pub fn shell_line(program: &Path, args: &[String]) -> String {
    std::iter::once(program.display().to_string())
        .chain(args.iter().cloned())
        .map(|w| shell_quote(&w))
        .collect::<Vec<_>>()
        .join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quoting_keeps_plain_words_and_quotes_the_rest() {
        assert_eq!(shell_quote("runs/a+b/k2"), "runs/a+b/k2");
        assert_eq!(
            shell_quote("proxy.hidden=[64, 64]"),
            "'proxy.hidden=[64, 64]'"
        );
        assert_eq!(shell_quote("it's"), "'it'\\''s'");
        assert_eq!(shell_quote(""), "''");
    }
}
