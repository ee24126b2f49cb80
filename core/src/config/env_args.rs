//! The env options every env command shares (`--env`, `--config`, `--set`) and the file they
//! read: [`EnvFile`], an `[env]` table plus an optional `[scores]` record.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use llpm_sim::{AnyEnv, EnvConfig, EnvName};
use serde::{Deserialize, Serialize};

use super::load::{load, load_str};
use super::shipped::shipped_config;

/// Which env to build: a name, a config file, and `--set` overrides.
#[derive(Debug, Clone, Args)]
pub struct EnvArgs {
    /// Env name. Same as `--set env.name=ENV`, applied before the other `--set`s; overrides
    /// the config file's `env.name`. Needed unless `--config` is given.
    #[arg(long, value_name = "ENV", required_unless_present = "config", value_parser = env_names())]
    pub env: Option<String>,
    /// TOML file with an `[env]` table (e.g. configs/car-hardware.toml); an optional `[scores]`
    /// table is read too, any other table is ignored (it belongs to other commands).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Override one config key, e.g. `--set env.car.path=path-i`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub sets: Vec<String>,
}

/// What the env commands read from a config file.
///
/// `[env]` is [`EnvConfig`] (unknown keys rejected). `[scores]` is [`Scores`]. Every other
/// top-level table (`[proxy]`, `[ppo]`, ...) is ignored here, so one file per env can serve
/// every command.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct EnvFile {
    /// The `[env]` table.
    pub env: EnvConfig,
    /// The `[scores]` table, if present.
    pub scores: Option<Scores>,
}

/// Reference task returns of one env: the 0 and 1 of the normalized score
/// `(R − random_return) / (expert_return − random_return)`. The `[scores]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scores {
    /// Mean task return of the uniform random policy (`llpm eval --policy random`).
    pub random_return: f64,
    /// Mean task return of the built-in expert (`llpm eval --policy expert`).
    pub expert_return: f64,
    /// Episodes both means are taken over.
    pub episodes: usize,
    /// The `--seed` both were measured with.
    pub seed: u64,
}

/// The names `--env` accepts: every [`EnvName`].
fn env_names() -> clap::builder::PossibleValuesParser {
    EnvName::ALL.map(EnvName::as_str).into()
}

impl EnvArgs {
    /// Loads the config file, or else the shipped config of `--env NAME` (its `[env]` and
    /// `[scores]`, as `llpm train` takes it), applies `--env` then the `--set`s, and validates
    /// `[env]`.
    pub fn load(&self) -> Result<EnvFile> {
        let mut sets = Vec::with_capacity(self.sets.len() + 1);
        if let Some(name) = &self.env {
            sets.push(format!("env.name={name}"));
        }
        sets.extend(self.sets.iter().cloned());
        let shipped = self.env.as_deref().and_then(shipped_config);
        let file: EnvFile = match (self.config.as_deref(), shipped) {
            (None, Some(text)) => load_str(text, "the shipped config", &sets)?,
            (path, _) => load(path, &sets)?,
        };
        file.env
            .validate()
            .with_context(|| format!("invalid [env] table{}", self.origin()))?;
        Ok(file)
    }

    /// Loads the config and builds the env it describes.
    pub fn build(&self) -> Result<(EnvFile, AnyEnv)> {
        let file = self.load()?;
        let env = AnyEnv::from_config(&file.env)
            .with_context(|| format!("building env `{}`{}", file.env.name, self.origin()))?;
        Ok((file, env))
    }

    /// ` (from FILE)` when a config file was given, for messages.
    fn origin(&self) -> String {
        self.config
            .as_ref()
            .map_or_else(String::new, |p| format!(" (from {p:?})"))
    }
}
