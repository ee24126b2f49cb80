//! [`RunConfig`]: every table of a training run, composed from the components' own configs.

use clap::ValueEnum;
use llpm_actors::ActorsConfig;
use llpm_learner::PpoConfig;
use llpm_proxy::{GaifoConfig, ProxyConfig, ProxyMethod};
use llpm_sim::EnvConfig;
use serde::{Deserialize, Serialize};

use crate::cli::Scores;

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
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self {
            method: Method::Llpm,
            total_steps: 200_000,
            trajectories: 10,
            eval_episodes: 50,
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
}
