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
    /// Off a terminal (a pipe, nohup, SLURM, or `CI` set), where the progress bar is hidden,
    /// log a progress line every this many iterations and after the last (0: about 20 lines
    /// per run).
    pub log_every: usize,
    /// Serve train.mcap's channels live to Foxglove (WebSocket) on this `PORT` (127.0.0.1) or
    /// `HOST:PORT`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub foxglove: Option<String>,
    /// What the state an episode terminated in is worth (docs/method.md §4).
    pub terminal: TerminalTreatment,
    /// The built-in expert's demonstrations include its failed episodes (the first
    /// `trajectories` episodes whatever their outcome; the ablation of llpm's
    /// successful-only demonstrations, docs/method.md §1). Off: successful episodes only.
    pub expert_failures: bool,
    /// The experiment variant (ablation) this run is a cell of (`llpm experiment`'s
    /// `[variants.NAME]`): a label that `llpm report` groups by; training ignores it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
}

/// `[train] terminal`: how GAE values the state an episode terminated in.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TerminalTreatment {
    /// State-only (the default): it absorbs, repeating for ever with the reward model's own
    /// reward at it, so that nothing of the env's success test reaches the learner.
    #[default]
    Absorb,
    /// The ablation: the env's termination meaning — a goal absorbs at the reward model's
    /// greatest reward, a failure at its least.
    Meaning,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            method: Method::Llpm,
            total_steps: 200_000,
            trajectories: 10,
            eval_episodes: 50,
            checkpoint_every: 1,
            log_every: 0,
            foxglove: None,
            terminal: TerminalTreatment::Absorb,
            expert_failures: false,
            variant: None,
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
    /// `[push]`: push each better policy to a robot car while training (`--push-to`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub push: Option<PushConfig>,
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
        if let Some(push) = &self.push {
            push.validate(self)?;
        }
        if let Some(zenoh) = self.transport.zenoh_session() {
            zenoh
                .validate()
                .context("invalid [transport.zenoh] table")?;
        }
        Ok(())
    }
}

/// The `[push]` table: while a car is trained, evaluate the policy every `every` iterations
/// and push it to car `car` (signed with `[transport] signing_key`, which the car trusts) when
/// it beats the last one the car accepted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PushConfig {
    /// The car's id (`llpm car --car ID`).
    pub car: u32,
    /// Zenoh endpoints of the car to connect to (it listens), e.g. ["tcp/10.0.0.7:7450"].
    pub connect: Vec<String>,
    /// Mutual TLS with the operator's certificate (`llpm certs`' `operator.pem`: a car takes
    /// policies from no other; `--push-tls-dir DIR`); absent, plain TCP.
    pub tls: Option<llpm_transport::net::TlsConfig>,
    /// Evaluate (and perhaps push) every this many iterations, and after the last one.
    pub every: usize,
    /// Deterministic episodes of each evaluation (seeded apart from the final one's).
    pub episodes: usize,
    /// Seconds to wait for the car to appear and acknowledge a push; the training goes on
    /// meanwhile.
    pub timeout_s: f64,
}

impl Default for PushConfig {
    fn default() -> Self {
        Self {
            car: 0,
            connect: Vec::new(),
            tls: None,
            every: 5,
            episodes: 10,
            timeout_s: 10.0,
        }
    }
}

impl PushConfig {
    fn validate(&self, run: &RunConfig) -> Result<()> {
        if run.env.name != llpm_sim::EnvName::Car {
            anyhow::bail!(
                "[push]: pushing to a car needs a car training, not [env] name = {:?}",
                run.env.name.as_str()
            );
        }
        if run.transport.signing_key.is_none() {
            anyhow::bail!(
                "[push]: a car takes only signed policies: set [transport] signing_key to the key whose .pub the car trusts"
            );
        }
        let session = ZenohConfig {
            connect: self.connect.clone(),
            tls: self.tls.clone(),
            insecure: run.transport.insecure,
            ..ZenohConfig::default()
        };
        session.validate().context("invalid [push] connect")?;
        if self.every == 0 || self.episodes == 0 {
            anyhow::bail!("[push]: every and episodes must be at least 1");
        }
        if !(self.timeout_s.is_finite() && self.timeout_s > 0.0) {
            anyhow::bail!(
                "[push] timeout_s = {}: expected seconds > 0",
                self.timeout_s
            );
        }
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
    /// Accept plain `tcp/` endpoints beyond loopback for the learner's Zenoh session and a
    /// `[push]` session (`--insecure`): unauthenticated, unencrypted, logged as a warning.
    /// Off, such an endpoint is refused: use `tls` (see `llpm certs`).
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub insecure: bool,
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            zenoh: None,
            stall_timeout_s: 30.0,
            start_timeout_s: 120.0,
            signing_key: None,
            insecure: false,
        }
    }
}

impl TransportConfig {
    /// The learner's `[transport.zenoh]` table with `[transport] insecure` applied.
    pub fn zenoh_session(&self) -> Option<ZenohConfig> {
        self.zenoh.clone().map(|mut zenoh| {
            zenoh.insecure |= self.insecure;
            zenoh
        })
    }
}
