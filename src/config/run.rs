//! [`RunConfig`]: every table of a training run, composed from the components' own configs.

use anyhow::{Context, Result};
use llpm_actors::ActorsConfig;
use llpm_learner::PpoConfig;
pub use llpm_proxy::Method;
use llpm_proxy::{GaifoConfig, ProxyConfig};
use llpm_sim::EnvConfig;
use llpm_transport::net::ZenohConfig;
use serde::{Deserialize, Serialize};

use super::env_args::Scores;

/// The `--method` parser: one of [`Method::ALL`]'s names.
pub fn method_value_parser() -> impl clap::builder::TypedValueParser<Value = Method> {
    use clap::builder::TypedValueParser;
    clap::builder::PossibleValuesParser::new(Method::ALL.map(Method::as_str))
        .map(|name| name.parse::<Method>().expect("a listed method name parses"))
}

/// The `[train]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Reward method.
    pub method: Method,
    /// Env steps to train for (rounded up to whole iterations).
    pub total_steps: usize,
    /// Expert trajectories to learn from.
    pub trajectories: usize,
    /// Episodes of the final deterministic evaluation.
    pub eval_episodes: usize,
    /// Write `checkpoints/latest.safetensors` every this many iterations (0: only at the end
    /// and on SIGINT/SIGTERM).
    pub checkpoint_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            method: Method::Llpm,
            total_steps: 200_000,
            trajectories: 10,
            eval_episodes: 50,
            checkpoint_every: 1,
        }
    }
}

/// A whole training run: the TOML file `llpm train --config` reads, also written resolved
/// to `RUN_DIR/config.toml`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RunConfig {
    /// The seed every RNG of the run derives from.
    pub seed: u64,
    /// `[env]`.
    pub env: EnvConfig,
    /// `[scores]`: reference returns for the normalized score (computed when absent).
    pub scores: Option<Scores>,
    /// `[train]`.
    pub train: TrainConfig,
    /// `[proxy]`.
    pub proxy: ProxyConfig,
    /// `[gaifo]`.
    pub gaifo: GaifoConfig,
    /// `[ppo]`.
    pub ppo: PpoConfig,
    /// `[actors]`.
    pub actors: ActorsConfig,
    /// `[transport]`.
    pub transport: TransportConfig,
    /// `[car]`: the car runtime's table (`llpm car`), allowed so that one car config serves
    /// both; training ignores it and does not write it out.
    #[serde(skip_serializing)]
    pub car: Option<toml::Table>,
}

impl RunConfig {
    /// Checks every table whose values could fail later, naming the first bad key.
    ///
    /// # Errors
    /// The table and key at fault, and what was expected.
    pub fn validate(&self) -> Result<()> {
        self.env.validate().context("invalid [env] table")?;
        self.actors.validate()?;
        self.ppo.validate()?;
        self.proxy.validate()?;
        self.gaifo.validate()?;
        Ok(())
    }
}

/// The `[transport]` table: how the learner reaches actors beyond its own processes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TransportConfig {
    /// `[transport.zenoh]`: the learner's Zenoh session for remote actors; absent, the run
    /// uses iceoryx2 on this host only.
    pub zenoh: Option<ZenohConfig>,
    /// Seconds without an accepted batch after which the learner asks every actor for one
    /// more batch of the current version (a remote actor may have left mid-batch).
    pub stall_timeout_s: f64,
    /// Seconds an actor process may take to deliver its first batch before the run fails.
    pub start_timeout_s: f64,
    /// The secret key file (`llpm keygen`) that signs the weights; absent, the learner makes
    /// a key for the run alone and writes its public half to `weights.pub` in the run
    /// directory (see `--trust-key` of `llpm actor`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub signing_key: Option<std::path::PathBuf>,
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            zenoh: None,
            stall_timeout_s: 30.0,
            start_timeout_s: 120.0,
            signing_key: None,
        }
    }
}
