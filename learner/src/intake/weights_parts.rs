//! [`WeightsParts`]: what a weights message carries, serialised once and replaced part by
//! part: the run config an actor builds from, the policy and the reward model. A policy or
//! reward model is replaced only once it reads back as an actor reads it.

use llpm_nn::{Policy, TensorFile};
use llpm_proxy::RewardModel;
use llpm_transport::{WeightsHeader, WeightsKind};

use super::error::WeightsPartError;

/// The three serialised parts of a weights message.
#[derive(Debug, Clone, Default)]
pub struct WeightsParts {
    /// The run config the actors read, TOML.
    pub config: String,
    /// The policy, safetensors.
    pub policy: Vec<u8>,
    /// The reward model, safetensors.
    pub reward: Vec<u8>,
}

impl WeightsParts {
    /// Serialises the parts; `config` is the run config's TOML as the actors read it.
    ///
    /// # Errors
    /// If a part cannot be serialised.
    pub fn new(
        config: String,
        policy: &Policy,
        reward: &RewardModel,
    ) -> Result<Self, WeightsPartError> {
        let mut parts = Self {
            config,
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
    pub fn set_policy(&mut self, policy: &Policy) -> Result<(), WeightsPartError> {
        let mut file = TensorFile::new();
        policy
            .write_to(&mut file)
            .map_err(WeightsPartError::PolicyWrite)?;
        let bytes = file.to_bytes().map_err(WeightsPartError::PolicyWrite)?;
        TensorFile::from_bytes(&bytes, "the updated policy")
            .and_then(|f| Policy::read_from(&f))
            .map_err(WeightsPartError::Policy)?;
        self.policy = bytes;
        Ok(())
    }

    /// Replaces the reward-model part, once it reads back as an actor reads it.
    ///
    /// # Errors
    /// If it cannot be serialised, or an actor would refuse it (the part is then unchanged).
    pub fn set_reward(&mut self, reward: &RewardModel) -> Result<(), WeightsPartError> {
        let mut file = TensorFile::new();
        reward
            .write_to(&mut file)
            .map_err(WeightsPartError::RewardWrite)?;
        let bytes = file.to_bytes().map_err(WeightsPartError::RewardFile)?;
        let read = TensorFile::from_bytes(&bytes, "the updated reward model")
            .map_err(WeightsPartError::RewardFile)?;
        RewardModel::read_from(&read).map_err(WeightsPartError::Reward)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_nn::{Activation, PolicyAction};
    use rand::SeedableRng;

    /// The message and every source of `err`, as `{:#}` of anyhow prints them.
    fn chain(err: &dyn std::error::Error) -> String {
        let mut text = err.to_string();
        let mut source = err.source();
        while let Some(e) = source {
            text.push_str(&format!(": {e}"));
            source = e.source();
        }
        text
    }

    #[test]
    fn a_non_finite_policy_is_never_published() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let action = PolicyAction::Continuous { act_dim: 2 };
        let mut policy = Policy::new(3, action, &[8], Activation::Tanh, &mut rng);
        let mut parts = WeightsParts::default();
        parts.set_policy(&policy).unwrap();
        let good = parts.policy.clone();
        policy.log_std[0] = f32::NAN;
        let err = chain(&parts.set_policy(&policy).unwrap_err());
        assert!(
            err.contains("not published") && err.contains("log_std"),
            "{err}"
        );
        assert_eq!(parts.policy, good, "the last good policy part is kept");
    }
}
