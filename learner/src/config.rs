//! The `[ppo]` table.

use serde::{Deserialize, Serialize};

/// PPO hyperparameters: the `[ppo]` table. Defaults are those of the common PPO references
/// (cleanrl's `ppo_continuous_action.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Adam learning rate (at the first update when annealed).
    pub lr: f32,
    /// Anneal the learning rate linearly to 0 over the run.
    pub anneal_lr: bool,
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub lambda: f32,
    /// Clip range ε of the probability ratio.
    pub clip: f32,
    /// Epochs over each iteration's samples.
    pub epochs: usize,
    /// Samples per minibatch.
    pub minibatch_size: usize,
    /// Samples per parallel gradient chunk (fixed, so results do not depend on threads).
    pub chunk_size: usize,
    /// Entropy bonus coefficient (0 for GAIfO, as the paper does).
    pub ent_coef: f32,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Gradient-norm clip, applied to the policy (with its log-std) and to the critic
    /// separately.
    pub max_grad_norm: f32,
    /// Clip the value loss around the old values with the same ε (cleanrl does; it needs
    /// returns of order 1, so it is off by default, as in stable-baselines3).
    pub clip_value_loss: bool,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Stop the epochs early once the approximate KL exceeds this (0: never).
    pub target_kl: f32,
    /// Hidden widths of the policy and value networks.
    pub hidden: Vec<usize>,
    /// Initial log-std of a continuous policy.
    pub log_std_init: f32,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            lr: 3e-4,
            anneal_lr: true,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            epochs: 10,
            minibatch_size: 64,
            chunk_size: 64,
            ent_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            clip_value_loss: false,
            norm_adv: true,
            target_kl: 0.0,
            hidden: vec![64, 64],
            log_std_init: 0.0,
        }
    }
}
