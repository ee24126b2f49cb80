//! [`RunConfig`]: every table of a training run, composed from the components' own configs.

use clap::ValueEnum;
use llpm_actors::ActorsConfig;
use llpm_learner::PpoConfig;
use llpm_proxy::{GaifoConfig, ProxyConfig, ProxyMethod};
use llpm_sim::EnvConfig;
use llpm_transport::net::ZenohConfig;
use serde::{Deserialize, Serialize};

use super::env_args::Scores;

/// How the reward that PPO optimises is obtained.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// LSO-LLPM with llpm's conditioning of the loss (see docs/method.md).
    Llpm,
    /// LSO-LLPM with the paper's loss exactly as written.
    LlpmPaper,
    /// GAIfO: a discriminator on (s, s'), trained online.
    Gaifo,
    /// Quadratic Lyapunov function ‖W(s − s*)‖², no fitting.
    Quadratic,
    /// Neural Lyapunov Control's Lyapunov risk.
    LyapRisk,
    /// PPO on the env's task reward (the upper reference).
    TrueReward,
}

impl Method {
    /// The name on the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Method::Llpm => "llpm",
            Method::LlpmPaper => "llpm-paper",
            Method::Gaifo => "gaifo",
            Method::Quadratic => "quadratic",
            Method::LyapRisk => "lyap-risk",
            Method::TrueReward => "true-reward",
        }
    }

    /// The proxy model this method fits, if it fits one.
    pub fn proxy_method(self) -> Option<ProxyMethod> {
        match self {
            Method::Llpm => Some(ProxyMethod::Llpm),
            Method::LlpmPaper => Some(ProxyMethod::LlpmPaper),
            Method::Quadratic => Some(ProxyMethod::Quadratic),
            Method::LyapRisk => Some(ProxyMethod::LyapRisk),
            Method::Gaifo | Method::TrueReward => None,
        }
    }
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
}

impl Default for TransportConfig {
    fn default() -> Self {
        Self {
            zenoh: None,
            stall_timeout_s: 30.0,
            start_timeout_s: 120.0,
        }
    }
}
