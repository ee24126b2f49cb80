//! What a weights message carries and how the binary builds and reads it: the resolved run
//! config (so that an actor needs nothing but the run id), the policy and the reward model.

use anyhow::{Context, Result};
use llpm_nn::{Policy, TensorFile};
use llpm_proxy::RewardModel;
use llpm_transport::{WeightsHeader, WeightsKind, WeightsMsg};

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

    /// Replaces the policy part.
    ///
    /// # Errors
    /// If it cannot be serialised.
    pub fn set_policy(&mut self, policy: &Policy) -> Result<()> {
        let mut file = TensorFile::new();
        policy.write_to(&mut file)?;
        self.policy = file.to_bytes()?;
        Ok(())
    }

    /// Replaces the reward-model part.
    ///
    /// # Errors
    /// If it cannot be serialised.
    pub fn set_reward(&mut self, reward: &RewardModel) -> Result<()> {
        let mut file = TensorFile::new();
        reward.write_to(&mut file)?;
        self.reward = file.to_bytes()?;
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

/// Reads the run config of a validated message.
///
/// # Errors
/// If the TOML does not parse as a run config.
pub fn read_config(msg: &WeightsMsg<'_>) -> Result<RunConfig> {
    toml::from_str(msg.config).context("weights message: the run config does not parse")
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
