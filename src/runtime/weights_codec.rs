//! What a weights message carries and how the binary builds and reads it: the resolved run
//! config (so that an actor needs nothing but the run id), the policy and the reward model.

use anyhow::{Context, Result};
use llpm_actors::Actor;
use llpm_nn::{Policy, TensorFile};
use llpm_proxy::RewardModel;
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};

use super::actor_seed;
use crate::config::RunConfig;

/// The three serialised parts of a weights message.
#[derive(Debug, Clone, Default)]
pub struct WeightsParts {
    /// The resolved run config, TOML.
    pub config: String,
    /// The policy, safetensors.
    pub policy: Vec<u8>,
    /// The reward model, safetensors.
    pub reward: Vec<u8>,
}

impl WeightsParts {
    /// Serialises the parts.
    ///
    /// # Errors
    /// If a part cannot be serialised.
    pub fn new(config: &RunConfig, policy: &Policy, reward: &RewardModel) -> Result<Self> {
        let mut parts = Self {
            config: toml::to_string(config).context("serialising the run config")?,
            ..Self::default()
        };
        parts.set_policy(policy)?;
        parts.set_reward(reward)?;
        Ok(parts)
    }

    /// Replaces the policy part, once it reads back as an actor reads it: a policy that
    /// went non-finite or out of bounds in an update is never published.
    ///
    /// # Errors
    /// If it cannot be serialised, or an actor would refuse it (the part is then unchanged).
    pub fn set_policy(&mut self, policy: &Policy) -> Result<()> {
        let mut file = TensorFile::new();
        policy.write_to(&mut file)?;
        let bytes = file.to_bytes()?;
        TensorFile::from_bytes(&bytes, "the updated policy")
            .and_then(|f| Policy::read_from(&f))
            .context("the PPO update left a policy that no actor would accept (not published; the last checkpoint holds the last good one)")?;
        self.policy = bytes;
        Ok(())
    }

    /// Replaces the reward-model part, once it reads back as an actor reads it.
    ///
    /// # Errors
    /// If it cannot be serialised, or an actor would refuse it (the part is then unchanged).
    pub fn set_reward(&mut self, reward: &RewardModel) -> Result<()> {
        let mut file = TensorFile::new();
        reward.write_to(&mut file)?;
        let bytes = file.to_bytes()?;
        let read = TensorFile::from_bytes(&bytes, "the updated reward model")
            .context("the updated reward model")?;
        RewardModel::read_from(&read)
            .context("the update left a reward model that no actor would accept (not published)")?;
        self.reward = bytes;
        Ok(())
    }

    /// The parts as the transport takes them.
    pub fn slices(&self) -> [&[u8]; 3] {
        [self.config.as_bytes(), &self.policy, &self.reward]
    }

    /// The header of version `version`, request `request`.
    pub fn header(
        &self,
        run_id: u64,
        version: u64,
        request: u64,
        kind: WeightsKind,
    ) -> WeightsHeader {
        WeightsHeader::new(run_id, version, request, kind, self.slices())
    }
}

/// Reads the run config of a validated message, and checks it as `llpm train` checks its own.
///
/// # Errors
/// If the TOML does not parse as a run config, or a value is out of range.
pub fn read_config(msg: &WeightsMsg<'_>) -> Result<RunConfig> {
    let config: RunConfig =
        toml::from_str(msg.config).context("weights message: the run config does not parse")?;
    config
        .validate()
        .context("weights message: the run config is invalid")?;
    Ok(config)
}

/// Builds actor `id` (restart count `incarnation`) from a validated message, as an actor does
/// on its first weights: the run config, the policy and reward model, and the env they must
/// fit.
///
/// # Errors
/// If any part is unusable or the parts do not fit together.
pub fn build_actor(msg: &WeightsMsg<'_>, id: u32, incarnation: u32) -> Result<(RunConfig, Actor)> {
    let config = read_config(msg)?;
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
    .with_context(|| format!("actor {id}: building from the run config"))?;
    Ok((config, actor))
}

/// Reads the policy and reward model of a validated message.
///
/// # Errors
/// If either safetensors part is malformed.
pub fn read_models(msg: &WeightsMsg<'_>) -> Result<(Policy, RewardModel)> {
    let policy = TensorFile::from_bytes(msg.policy, "weights message policy")
        .and_then(|f| Policy::read_from(&f))
        .context("weights message: bad policy")?;
    let file = TensorFile::from_bytes(msg.reward, "weights message reward model")
        .context("weights message: bad reward model")?;
    let reward = RewardModel::read_from(&file).context("weights message: bad reward model")?;
    Ok((policy, reward))
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_nn::{Activation, PolicyAction};
    use rand::SeedableRng;

    #[test]
    fn a_non_finite_policy_is_never_published() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let action = PolicyAction::Continuous { act_dim: 2 };
        let mut policy = Policy::new(3, action, &[8], Activation::Tanh, &mut rng);
        let mut parts = WeightsParts::default();
        parts.set_policy(&policy).unwrap();
        let good = parts.policy.clone();
        policy.log_std[0] = f32::NAN;
        let err = format!("{:#}", parts.set_policy(&policy).unwrap_err());
        assert!(
            err.contains("not published") && err.contains("log_std"),
            "{err}"
        );
        assert_eq!(parts.policy, good, "the last good policy part is kept");
    }
}
