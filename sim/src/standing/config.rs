//! The `[env.hopper]` ([`HopperConfig`]) and `[env.walker]` ([`WalkerConfig`]) tables.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Hopper standing options: the `[env.hopper]` table (used by `hopper-standing`).
///
/// Reward per healthy step `exp(−cost)` with
/// `cost = height_weight·(z − z*)² + angle_weight·(θ − θ*)² + joint_weight·Σ(q_j − q_j*)²
/// + velocity_weight·Σ clip(q̇, ±10)² + ctrl_weight·Σ a²` (see [`crate::Standing`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HopperConfig {
    /// Reset noise ε: every `qpos` entry, then every `qvel` entry, gets `U(−ε, ε)` added to
    /// the default pose at rest (Gymnasium's `reset_noise_scale`, there 5e-3).
    pub reset_noise: f64,
    /// Time limit in control steps (Gymnasium: 1000).
    pub max_episode_steps: usize,
    /// Weight of the squared torso height error (1/m²).
    pub height_weight: f64,
    /// Weight of the squared torso pitch error (1/rad²).
    pub angle_weight: f64,
    /// Weight of the summed squared joint angle errors (1/rad²).
    pub joint_weight: f64,
    /// Weight of the summed squared (clipped) velocities, root and joints.
    pub velocity_weight: f64,
    /// Weight of the summed squared (clipped) actions.
    pub ctrl_weight: f64,
}

impl Default for HopperConfig {
    fn default() -> Self {
        Self {
            reset_noise: 0.05,
            max_episode_steps: 1000,
            height_weight: 10.0,
            angle_weight: 10.0,
            joint_weight: 1.0,
            velocity_weight: 0.01,
            ctrl_weight: 0.01,
        }
    }
}

/// Walker standing options: the `[env.walker]` table (used by `walker-standing`). Same keys
/// and reward as [`HopperConfig`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WalkerConfig {
    /// Reset noise ε: every `qpos` entry, then every `qvel` entry, gets `U(−ε, ε)` added to
    /// the default pose at rest (Gymnasium's `reset_noise_scale`, there 5e-3).
    pub reset_noise: f64,
    /// Time limit in control steps (Gymnasium: 1000).
    pub max_episode_steps: usize,
    /// Weight of the squared torso height error (1/m²).
    pub height_weight: f64,
    /// Weight of the squared torso pitch error (1/rad²).
    pub angle_weight: f64,
    /// Weight of the summed squared joint angle errors (1/rad²).
    pub joint_weight: f64,
    /// Weight of the summed squared (clipped) velocities, root and joints.
    pub velocity_weight: f64,
    /// Weight of the summed squared (clipped) actions.
    pub ctrl_weight: f64,
}

impl Default for WalkerConfig {
    fn default() -> Self {
        Self {
            reset_noise: 0.05,
            max_episode_steps: 1000,
            height_weight: 10.0,
            angle_weight: 10.0,
            joint_weight: 1.0,
            velocity_weight: 0.01,
            ctrl_weight: 0.01,
        }
    }
}

/// The options both tables share, as the env uses them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct TaskParams {
    pub reset_noise: f64,
    pub max_episode_steps: usize,
    /// Height, angle, joint, velocity, ctrl weights.
    pub weights: [f64; 5],
}

impl TaskParams {
    fn validate(&self, table: &'static str) -> Result<(), ConfigError> {
        const KEYS: [[&str; 7]; 2] = [
            [
                "hopper.reset_noise",
                "hopper.height_weight",
                "hopper.angle_weight",
                "hopper.joint_weight",
                "hopper.velocity_weight",
                "hopper.ctrl_weight",
                "hopper.max_episode_steps",
            ],
            [
                "walker.reset_noise",
                "walker.height_weight",
                "walker.angle_weight",
                "walker.joint_weight",
                "walker.velocity_weight",
                "walker.ctrl_weight",
                "walker.max_episode_steps",
            ],
        ];
        let keys = &KEYS[usize::from(table == "walker")];
        let values = [
            self.reset_noise,
            self.weights[0],
            self.weights[1],
            self.weights[2],
            self.weights[3],
            self.weights[4],
        ];
        for (field, v) in keys.iter().zip(values) {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::Field {
                    field,
                    value: v.to_string(),
                    expected: "a finite number >= 0",
                });
            }
        }
        if self.max_episode_steps == 0 {
            return Err(ConfigError::Field {
                field: keys[6],
                value: "0".into(),
                expected: "at least 1",
            });
        }
        Ok(())
    }
}

impl HopperConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params().validate("hopper")
    }

    pub(crate) fn params(&self) -> TaskParams {
        TaskParams {
            reset_noise: self.reset_noise,
            max_episode_steps: self.max_episode_steps,
            weights: [
                self.height_weight,
                self.angle_weight,
                self.joint_weight,
                self.velocity_weight,
                self.ctrl_weight,
            ],
        }
    }
}

impl WalkerConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.params().validate("walker")
    }

    pub(crate) fn params(&self) -> TaskParams {
        TaskParams {
            reset_noise: self.reset_noise,
            max_episode_steps: self.max_episode_steps,
            weights: [
                self.height_weight,
                self.angle_weight,
                self.joint_weight,
                self.velocity_weight,
                self.ctrl_weight,
            ],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_noise_and_zero_time_limit_name_the_key() {
        let c = HopperConfig {
            reset_noise: -1.0,
            ..HopperConfig::default()
        };
        assert!(c
            .validate()
            .unwrap_err()
            .to_string()
            .contains("hopper.reset_noise"));
        let c = WalkerConfig {
            max_episode_steps: 0,
            ..WalkerConfig::default()
        };
        let err = c.validate().unwrap_err().to_string();
        assert!(err.contains("walker.max_episode_steps"), "{err}");
        assert!(HopperConfig::default().validate().is_ok());
        assert!(WalkerConfig::default().validate().is_ok());
    }
}
