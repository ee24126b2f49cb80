//! Env configs: the `[env]` table of the configs llpm ships (`configs/NAME.toml`, compiled
//! in, as the `llpm` binary resolves `--env NAME`) or of a TOML file the caller names.

use std::path::Path;

use llpm_sim::{EnvConfig, EnvName};
use pyo3::prelude::*;

use crate::error::{BindingError, Result};

/// The text of the config llpm ships for env `name` (`configs/NAME.toml`).
///
/// Raises `ValueError` for a name llpm ships no config for.
#[pyfunction]
pub fn shipped_config(name: &str) -> PyResult<&'static str> {
    Ok(shipped_text(name)?)
}

/// The env names llpm knows, as on its command line.
#[pyfunction]
pub fn env_names() -> Vec<&'static str> {
    EnvName::ALL.iter().map(|n| n.as_str()).collect()
}

fn shipped_text(name: &str) -> Result<&'static str> {
    llpm_sim::shipped_config(name).ok_or_else(|| BindingError::Config {
            origin: format!("env {name:?}"),
            reason: format!(
                "no shipped config, expected one of {}",
                env_names().join(", ")
            ),
        })
}

/// The env config: the `[env]` table of `file` if given (its `name` must be `name` when both
/// are given), else the shipped config of `name`.
pub fn env_config(name: Option<&str>, file: Option<&Path>) -> Result<EnvConfig> {
    let config = match (file, name) {
        (Some(path), _) => {
            let text = std::fs::read_to_string(path).map_err(|source| BindingError::Io {
                path: path.to_path_buf(),
                source,
            })?;
            parse_env_table(&text, &format!("{path:?}"))?
        }
        (None, Some(name)) => parse_env_table(
            shipped_text(name)?,
            &format!("configs/{name}.toml (shipped)"),
        )?,
        (None, None) => return Err(crate::error::argument("give an env name or a config file")),
    };
    if let Some(name) = name {
        let want: EnvName = name.parse()?;
        if config.name != want {
            return Err(BindingError::Config {
                origin: file.map_or_else(String::new, |p| format!("{p:?}")),
                reason: format!(
                    "[env] name is {:?}, expected {name:?}",
                    config.name.as_str()
                ),
            });
        }
    }
    config.validate()?;
    Ok(config)
}

/// The `[env]` table of a config text (absent: the defaults, i.e. Acrobot).
fn parse_env_table(text: &str, origin: &str) -> Result<EnvConfig> {
    let bad = |reason: String| BindingError::Config {
        origin: origin.to_string(),
        reason,
    };
    let table: toml::Table = text
        .parse()
        .map_err(|e| bad(format!("not valid TOML: {e}")))?;
    match table.get("env") {
        None => Ok(EnvConfig::default()),
        Some(toml::Value::Table(env)) => toml::Value::Table(env.clone())
            .try_into()
            .map_err(|e| bad(format!("[env]: {e}"))),
        Some(_) => Err(bad("`env` is not a table".into())),
    }
}
