//! Loading a [`RunConfig`]: the shipped per-env config (embedded in the binary), or a file,
//! then `--set` overrides.

use std::path::Path;

use anyhow::{bail, Result};

use super::load::{from_table, load_str_table, load_table};
use super::run::RunConfig;

/// The shipped config text of env `name`, if llpm ships one (`configs/NAME.toml`).
pub use llpm_sim::shipped_config;

/// Loads the run config: `file` if given, else the shipped config of `env`, else defaults;
/// then `env.name = env` and the `sets`; where remote actors may join, the fleet's collection
/// scheme for the `[actors]` keys the config leaves unset ([`FLEET_TAKE`]).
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
    let (mut table, origin) = match (file, env.and_then(shipped_config)) {
        (Some(path), _) => (load_table(Some(path), &all)?, format!("{path:?}")),
        (None, Some(text)) => (
            load_str_table(text, "the shipped config", &all)?,
            "the shipped config".to_owned(),
        ),
        (None, None) => match env {
            Some(_) => (load_table(None, &all)?, "the built-in defaults".to_owned()),
            None => bail!("give --env or --config"),
        },
    };
    let defaulted = fleet_defaults(&mut table);
    if !defaulted.is_empty() {
        tracing::info!(
            "remote actors may join ([transport.zenoh]): [actors] {} (the fleet's defaults, which train on the remote actors' batches; set them to choose another scheme)",
            defaulted.join(", ")
        );
    }
    from_table(table, &origin)
}

/// `[actors] take` of a run whose remote actors may join (a `[transport.zenoh]` table, as
/// `--listen` makes) unless its config sets it: with the synchronous fixed take, a learner
/// with 2 local actors and 3 remote ones dropped 60% of the batches as stale; with `"all"`
/// and [`FLEET_MAX_LAG`], almost none (docs/architecture.md, "Sync protocol").
pub const FLEET_TAKE: &str = "all";
/// `[actors] max_lag` of such a run unless its config sets it.
pub const FLEET_MAX_LAG: i64 = 2;

/// Sets the fleet's scheme ([`FLEET_TAKE`], [`FLEET_MAX_LAG`]) for the `[actors]` keys a table
/// with `[transport.zenoh]` leaves unset; returns the keys it set, as `key = value`.
fn fleet_defaults(table: &mut toml::Table) -> Vec<String> {
    if !table
        .get("transport")
        .and_then(|t| t.as_table())
        .is_some_and(|t| t.contains_key("zenoh"))
    {
        return Vec::new();
    }
    let Some(actors) = table
        .entry("actors")
        .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        .as_table_mut()
    else {
        // Not a table: deserializing says so.
        return Vec::new();
    };
    let mut set = Vec::new();
    if !actors.contains_key("take") {
        actors.insert("take".into(), FLEET_TAKE.into());
        set.push(format!("take = {FLEET_TAKE:?}"));
    }
    if !actors.contains_key("max_lag") {
        actors.insert("max_lag".into(), FLEET_MAX_LAG.into());
        set.push(format!("max_lag = {FLEET_MAX_LAG}"));
    }
    set
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_transport::schedule::Take;

    #[test]
    fn remote_actors_get_the_fleet_scheme_unless_the_config_sets_one() {
        let load = |sets: &[&str]| {
            let sets: Vec<String> = sets.iter().map(|s| (*s).to_owned()).collect();
            load_run_config(Some("car"), None, &sets).unwrap()
        };
        // No remote actors: the defaults as before (the golden runs').
        let local = load(&[]);
        assert_eq!((local.actors.take, local.actors.max_lag), (Take::Fixed, 0));
        // `--listen` makes a [transport.zenoh] table.
        let listen = "transport.zenoh.listen=[\"tcp/127.0.0.1:7447\"]";
        let fleet = load(&[listen]);
        assert_eq!((fleet.actors.take, fleet.actors.max_lag), (Take::All, 2));
        // What the user sets stays, key by key.
        let fixed = load(&[listen, "actors.take=\"fixed\""]);
        assert_eq!((fixed.actors.take, fixed.actors.max_lag), (Take::Fixed, 2));
        let sync = load(&[listen, "actors.max_lag=0"]);
        assert_eq!((sync.actors.take, sync.actors.max_lag), (Take::All, 0));
    }
}
