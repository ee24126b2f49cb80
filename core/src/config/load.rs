//! Loading typed configuration: a TOML file, then `--set key=value` patches, then one
//! deserialize into the component's struct (unknown keys are rejected there).

use std::path::Path;

use anyhow::{bail, Context, Result};
use serde::de::DeserializeOwned;
use toml::{Table, Value};

/// Reads `file` (or starts from an empty table), applies each `key.path=value` override,
/// and deserializes the result into `T`, whose defaults fill every absent field.
///
/// A value is parsed as TOML (`3e-4`, `true`, `"text"`, `[1, 2]`); anything that is not valid
/// TOML is taken as a bare string, so `--set env.name=car` works without quotes.
pub fn load<T: DeserializeOwned>(file: Option<&Path>, sets: &[String]) -> Result<T> {
    let table = load_table(file, sets)?;
    let origin = file.map_or_else(|| "the built-in defaults".to_string(), |p| format!("{p:?}"));
    from_table(table, &origin)
}

/// The table [`load`] deserializes: `file` (or an empty table) with the `sets` applied.
pub(super) fn load_table(file: Option<&Path>, sets: &[String]) -> Result<Table> {
    let mut table = match file {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .with_context(|| format!("reading config file {path:?}"))?;
            text.parse::<Table>()
                .with_context(|| format!("{path:?} is not valid TOML"))?
        }
        None => Table::new(),
    };
    for set in sets {
        apply_set(&mut table, set)?;
    }
    Ok(table)
}

/// As [`load`], from TOML `text` named `origin` in messages (e.g. a config shipped in the
/// binary).
pub fn load_str<T: DeserializeOwned>(text: &str, origin: &str, sets: &[String]) -> Result<T> {
    from_table(load_str_table(text, origin, sets)?, origin)
}

/// The table [`load_str`] deserializes.
pub(super) fn load_str_table(text: &str, origin: &str, sets: &[String]) -> Result<Table> {
    let mut table = text
        .parse::<Table>()
        .with_context(|| format!("{origin} is not valid TOML"))?;
    for set in sets {
        apply_set(&mut table, set)?;
    }
    Ok(table)
}

/// Deserializes `table` (read from `origin`, named in messages).
pub(super) fn from_table<T: DeserializeOwned>(table: Table, origin: &str) -> Result<T> {
    Value::Table(table)
        .try_into()
        .with_context(|| format!("invalid configuration (from {origin} and --set)"))
}

/// Applies one `a.b.c=value` override to `table`, creating tables on the way.
fn apply_set(table: &mut Table, set: &str) -> Result<()> {
    let Some((key, raw)) = set.split_once('=') else {
        bail!("--set {set:?}: expected key.path=value");
    };
    let parts: Vec<&str> = key.trim().split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("--set {set:?}: key {key:?} has an empty component");
    }
    let value = parse_value(raw.trim());
    let (last, path) = parts.split_last().expect("split gives at least one part");
    let mut node = table;
    for part in path {
        let entry = node
            .entry(part.to_string())
            .or_insert_with(|| Value::Table(Table::new()));
        node = entry
            .as_table_mut()
            .with_context(|| format!("--set {set:?}: `{part}` is not a table"))?;
    }
    node.insert(last.to_string(), value);
    Ok(())
}

fn parse_value(raw: &str) -> Value {
    format!("v = {raw}")
        .parse::<Table>()
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| Value::String(raw.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize, PartialEq)]
    #[serde(default, deny_unknown_fields)]
    struct Ppo {
        lr: f64,
        epochs: u32,
    }
    impl Default for Ppo {
        fn default() -> Self {
            Self {
                lr: 3e-4,
                epochs: 10,
            }
        }
    }
    #[derive(Debug, Deserialize, PartialEq, Default)]
    #[serde(default, deny_unknown_fields)]
    struct Run {
        name: String,
        ppo: Ppo,
    }

    #[test]
    fn set_overrides_file_values_and_defaults_fill_the_rest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(&path, "name = \"a\"\n[ppo]\nepochs = 3\n").unwrap();
        let run: Run = load(Some(&path), &["ppo.lr=1e-4".into(), "name=car".into()]).unwrap();
        assert_eq!(
            run,
            Run {
                name: "car".into(),
                ppo: Ppo {
                    lr: 1e-4,
                    epochs: 3
                }
            }
        );
    }

    #[test]
    fn unknown_keys_and_malformed_sets_are_errors() {
        let err = load::<Run>(None, &["ppo.lrr=1".into()]).unwrap_err();
        assert!(
            format!("{err:#}").contains("unknown field `lrr`"),
            "{err:#}"
        );
        let err = load::<Run>(None, &["ppo.lr".into()]).unwrap_err();
        assert!(format!("{err:#}").contains("expected key.path=value"));
        let err = load::<Run>(None, &["name.x=1".into(), "name.x.y=2".into()]).unwrap_err();
        assert!(format!("{err:#}").contains("`x` is not a table"), "{err:#}");
        let err = load::<Run>(None, &["ppo.epochs=many".into()]).unwrap_err();
        assert!(
            format!("{err:#}").contains("invalid configuration"),
            "{err:#}"
        );
    }
}
