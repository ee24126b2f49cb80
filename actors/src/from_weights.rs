//! An actor built from a weights message: the sections of the run config an actor reads
//! ([`ActorRunConfig`]), the policy and reward model, and the seed of an incarnation.

use llpm_nn::{Policy, TensorFile};
use llpm_proxy::RewardModel;
use llpm_sim::EnvConfig;
use llpm_transport::WeightsMsg;
use serde::{Deserialize, Serialize};

use crate::{Actor, ActorLoopError, ActorsConfig};

/// What an actor reads of the run config a weights message carries: the seed, `[env]` and
/// `[actors]`. Other tables of the run's config are ignored.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ActorRunConfig {
    /// The seed every RNG of the run derives from.
    pub seed: u64,
    /// `[env]`.
    pub env: EnvConfig,
    /// `[actors]`.
    pub actors: ActorsConfig,
}

impl ActorRunConfig {
    /// Parses the config part of a weights message and checks `[env]` and `[actors]` as the
    /// learner checks its own.
    ///
    /// # Errors
    /// If the TOML does not parse, or a value is out of range.
    pub fn from_toml(text: &str) -> Result<Self, ActorLoopError> {
        let config: Self = toml::from_str(text).map_err(ActorLoopError::ConfigSyntax)?;
        config.env.validate().map_err(ActorLoopError::EnvConfig)?;
        config
            .actors
            .validate()
            .map_err(ActorLoopError::ActorsConfig)?;
        Ok(config)
    }
}

/// The seed an actor of incarnation `incarnation` builds its envs and sampler from: the run
/// seed itself at first (so processes and threads match), derived streams after restarts
/// and resumes (so a restarted actor does not replay its predecessor's episodes).
pub fn actor_seed(seed: u64, incarnation: u32) -> u64 {
    match incarnation {
        0 => seed,
        r => llpm_sim::derive_seed(seed, llpm_sim::streams::RESTART_STREAM, u64::from(r)),
    }
}

/// Builds actor `id` (restart count `incarnation`) from a validated message, as an actor does
/// on its first weights: the run config, the policy and reward model, and the env they must
/// fit.
///
/// # Errors
/// If any part is unusable or the parts do not fit together.
pub fn build_actor(
    msg: &WeightsMsg<'_>,
    id: u32,
    incarnation: u32,
) -> Result<(ActorRunConfig, Actor), ActorLoopError> {
    let config = ActorRunConfig::from_toml(msg.config)?;
    let (policy, reward) = read_models(msg)?;
    let actor = Actor::new(
        id,
        &config.env,
        config.actors.envs_per_actor,
        config.actors.steps_per_env,
        actor_seed(config.seed, incarnation),
        policy,
        reward,
    )
    .map_err(|source| ActorLoopError::Build { id, source })?;
    Ok((config, actor))
}

/// Reads the policy and reward model of a validated message.
///
/// # Errors
/// If either safetensors part is malformed.
pub fn read_models(msg: &WeightsMsg<'_>) -> Result<(Policy, RewardModel), ActorLoopError> {
    let policy = TensorFile::from_bytes(msg.policy, "weights message policy")
        .and_then(|f| Policy::read_from(&f))
        .map_err(ActorLoopError::Policy)?;
    let file = TensorFile::from_bytes(msg.reward, "weights message reward model")
        .map_err(ActorLoopError::RewardFile)?;
    let reward = RewardModel::read_from(&file).map_err(ActorLoopError::Reward)?;
    Ok((policy, reward))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn actor_seeds_are_the_run_seed_first_then_distinct_streams() {
        assert_eq!(actor_seed(42, 0), 42);
        let seeds: Vec<u64> = (0..5).map(|r| actor_seed(42, r)).collect();
        for (i, a) in seeds.iter().enumerate() {
            for b in &seeds[i + 1..] {
                assert_ne!(a, b, "{seeds:?}");
            }
        }
        assert_eq!(actor_seed(42, 3), seeds[3], "the same seed again");
        assert_ne!(actor_seed(43, 1), actor_seed(42, 1));
    }

    #[test]
    fn an_actor_reads_its_sections_of_a_whole_run_config_and_checks_them() {
        let text =
            "seed = 7\n[env]\nname = \"car\"\n[actors]\nenvs_per_actor = 3\n[ppo]\nlr = 1e-4\n";
        let config = ActorRunConfig::from_toml(text).unwrap();
        assert_eq!(config.seed, 7);
        assert_eq!(config.actors.envs_per_actor, 3);
        assert_eq!(config.env.name, llpm_sim::EnvName::Car);
        let bad = "[actors]\nenvs_per_actor = 0\n";
        let err = ActorRunConfig::from_toml(bad).unwrap_err();
        let chain = format!("{err}: {}", std::error::Error::source(&err).unwrap());
        assert!(chain.contains("envs_per_actor"), "{chain}");
    }
}
