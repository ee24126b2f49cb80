//! Loading a [`RunConfig`]: the shipped per-env config (embedded in the binary), or a file,
//! then `--set` overrides.

use std::path::Path;

use anyhow::{bail, Result};

use super::load::{load, load_str};
use super::run::RunConfig;

/// The shipped config text of env `name`, if llpm ships one (`configs/NAME.toml`).
pub use llpm_sim::shipped_config;

/// Loads the run config: `file` if given, else the shipped config of `env`, else defaults;
/// then `env.name = env` and the `sets`.
pub fn load_run_config(
    env: Option<&str>,
    file: Option<&Path>,
    sets: &[String],
) -> Result<RunConfig> {
    let mut all = Vec::new();
    if let Some(name) = env {
        all.push(format!("env.name={name}"));
    }
    all.extend(sets.iter().cloned());
    let config: RunConfig = match (file, env.and_then(shipped_config)) {
        (Some(path), _) => load(Some(path), &all)?,
        (None, Some(text)) => load_str(text, "the shipped config", &all)?,
        (None, None) => match env {
            Some(_) => load(None, &all)?,
            None => bail!("give --env or --config"),
        },
    };
    Ok(config)
}
