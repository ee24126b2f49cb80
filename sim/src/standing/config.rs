//! [`StandingConfig`]: the `[env.hopper]` and `[env.walker]` tables.

use serde::{Deserialize, Serialize};

use super::robot::Robot;
use crate::error::ConfigError;

/// Standing task options: the `[env.hopper]` table (used by `hopper-standing`) and the
/// `[env.walker]` table (used by `walker-standing`), the same keys and defaults for both.
///
/// Reward per healthy step `exp(−cost)` with
/// `cost = height_weight·(z − z*)² + angle_weight·(θ − θ*)² + joint_weight·Σ(q_j − q_j*)²
/// + velocity_weight·Σ clip(q̇, ±10)² + ctrl_weight·Σ a²` (see [`crate::Standing`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StandingConfig {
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

impl Default for StandingConfig {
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

impl StandingConfig {
    /// Checks ranges of the table that configures `robot`.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key in `robot`'s table (`hopper.reset_noise`,
    /// `walker.max_episode_steps`, ...).
    pub fn validate(&self, robot: Robot) -> Result<(), ConfigError> {
        let [noise, height, angle, joint, velocity, ctrl, steps] = match robot {
            Robot::Hopper => [
                "hopper.reset_noise",
                "hopper.height_weight",
                "hopper.angle_weight",
                "hopper.joint_weight",
                "hopper.velocity_weight",
                "hopper.ctrl_weight",
                "hopper.max_episode_steps",
            ],
            Robot::Walker => [
                "walker.reset_noise",
                "walker.height_weight",
                "walker.angle_weight",
                "walker.joint_weight",
                "walker.velocity_weight",
                "walker.ctrl_weight",
                "walker.max_episode_steps",
            ],
        };
        ConfigError::check_fields(
            &[
                (noise, self.reset_noise),
                (height, self.height_weight),
                (angle, self.angle_weight),
                (joint, self.joint_weight),
                (velocity, self.velocity_weight),
                (ctrl, self.ctrl_weight),
            ],
            |v| v.is_finite() && v >= 0.0,
            "a finite number >= 0",
        )?;
        ConfigError::check_fields(&[(steps, self.max_episode_steps)], |v| v > 0, "at least 1")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_noise_and_zero_time_limit_name_the_key() {
        let c = StandingConfig {
            reset_noise: -1.0,
            ..StandingConfig::default()
        };
        let err = c.validate(Robot::Hopper).unwrap_err().to_string();
        assert!(err.contains("hopper.reset_noise"), "{err}");
        let c = StandingConfig {
            max_episode_steps: 0,
            ..StandingConfig::default()
        };
        let err = c.validate(Robot::Walker).unwrap_err().to_string();
        assert!(err.contains("walker.max_episode_steps"), "{err}");
        assert!(StandingConfig::default().validate(Robot::Hopper).is_ok());
        assert!(StandingConfig::default().validate(Robot::Walker).is_ok());
    }
}
