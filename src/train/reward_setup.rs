//! Building the reward model a method trains with, and the value of terminal states.

use std::path::PathBuf;

use anyhow::{Context, Result};
use llpm_proxy::{
    fit_proxy, Discriminator, ExpertDataset, FitReport, FitTask, ProxyConfig, ProxyReward,
    RewardModel, RewardTransform,
};
use llpm_sim::{EnvSpec, TerminationMeaning};

use crate::config::{Method, RunConfig};

/// Where the expert trajectories come from.
#[derive(Debug, Clone)]
pub enum ExpertSource {
    /// A dataset written by `llpm expert` (a directory, or an NPZ/CSV file).
    Path(PathBuf),
    /// Run the env's built-in expert.
    BuiltIn,
}

/// The reward model of `config.train.method`, and for GAIfO the discriminator to keep
/// training, and for fitted proxies the fit report.
///
/// # Errors
/// A failed or degenerate fit, with the method named.
pub fn build_reward(
    config: &RunConfig,
    spec: &EnvSpec,
    dataset: &ExpertDataset,
) -> Result<(RewardModel, Option<Discriminator>, Option<FitReport>)> {
    let method = config.train.method;
    match method {
        Method::TrueReward => Ok((RewardModel::Task, None, None)),
        Method::Gaifo => {
            let disc = Discriminator::new(dataset, config.gaifo.clone(), config.seed ^ 0x6a1f);
            Ok((RewardModel::Gaifo(disc.reward().clone()), Some(disc), None))
        }
        _ => {
            let proxy = ProxyConfig {
                method: method.proxy_method().expect("a proxy method"),
                ..config.proxy.clone()
            };
            let task = FitTask {
                dataset,
                goal: &spec.goal_obs,
                dt_s: spec.dt_s,
                final_is_goal: spec.termination == TerminationMeaning::Success,
            };
            let (model, report) = fit_proxy(task, &proxy, config.seed)
                .with_context(|| format!("fitting the {} proxy", method.as_str()))?;
            let reward = RewardModel::Proxy(ProxyReward {
                model,
                transform: RewardTransform::from_config(&proxy, spec.dt_s),
            });
            Ok((reward, None, Some(report)))
        }
    }
}

/// The value of a terminal state: the reward of staying absorbed for ever, `r / (1 − γ)`.
///
/// Success absorbs at the goal (the model's greatest reward), failure at the worst state (its
/// least reward), so that no reward pays for ending early or for avoiding the goal. llpm's
/// task rewards absorb at 0 either way: Acrobot pays −1 per step and 0 at the goal, the
/// failure envs pay `exp(−cost) ∈ (0, 1]` per step.
pub fn terminal_value(reward: &RewardModel, meaning: TerminationMeaning, gamma: f32) -> f32 {
    let absorbed = match (reward.bounds(), meaning) {
        (None, _) => 0.0,
        (Some((_, hi)), TerminationMeaning::Success) => hi,
        (Some((lo, _)), TerminationMeaning::Failure) => lo,
    };
    absorbed / (1.0 - gamma)
}
