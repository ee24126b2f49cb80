//! [`QuadrotorConfig`]: the `[env.quadrotor]` table.

use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Quadrotor options: the `[env.quadrotor]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct QuadrotorConfig {
    /// Control period `Δt` (s): rotor speeds are held this long.
    pub control_period_s: f64,
    /// RK4 steps per control period (internal step `control_period_s / substeps`).
    pub substeps: usize,
    /// Time limit in control periods.
    pub max_episode_steps: usize,
    /// Action `±1` changes a rotor's speed by this fraction of the hover speed.
    pub speed_range_frac: f64,
    /// Reset: position offset per axis drawn from `U(−x, x)` (m).
    pub reset_position_m: f64,
    /// Reset: velocity per axis from `U(−x, x)` (m/s).
    pub reset_velocity_mps: f64,
    /// Reset: roll, pitch and yaw each from `U(−x, x)` (rad).
    pub reset_angle_rad: f64,
    /// Reset: body rates each from `U(−x, x)` (rad/s).
    pub reset_rate_radps: f64,
    /// Height of the hover target above the ground (m); below the ground is a crash.
    pub target_height_m: f64,
}

impl Default for QuadrotorConfig {
    fn default() -> Self {
        Self {
            control_period_s: 0.05,
            substeps: 10,
            max_episode_steps: 200,
            speed_range_frac: 0.5,
            reset_position_m: 1.0,
            reset_velocity_mps: 0.5,
            reset_angle_rad: 0.3,
            reset_rate_radps: 0.3,
            target_height_m: 2.0,
        }
    }
}

impl QuadrotorConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_fields(
            &[
                ("quadrotor.control_period_s", self.control_period_s),
                ("quadrotor.target_height_m", self.target_height_m),
            ],
            |v| v.is_finite() && v > 0.0,
            "a number > 0",
        )?;
        ConfigError::check_fields(
            &[
                ("quadrotor.reset_position_m", self.reset_position_m),
                ("quadrotor.reset_velocity_mps", self.reset_velocity_mps),
                ("quadrotor.reset_angle_rad", self.reset_angle_rad),
                ("quadrotor.reset_rate_radps", self.reset_rate_radps),
            ],
            |v| v.is_finite() && v >= 0.0,
            "a number >= 0",
        )?;
        ConfigError::check_fields(
            &[("quadrotor.speed_range_frac", self.speed_range_frac)],
            |v| v > 0.0 && v <= 1.0,
            "in (0, 1]",
        )?;
        ConfigError::check_fields(
            &[
                ("quadrotor.substeps", self.substeps),
                ("quadrotor.max_episode_steps", self.max_episode_steps),
            ],
            |v| v > 0,
            "at least 1",
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_options_name_their_key() {
        let bad = |c: QuadrotorConfig| c.validate().unwrap_err().to_string();
        let d = QuadrotorConfig::default;
        let err = bad(QuadrotorConfig {
            target_height_m: 0.0,
            ..d()
        });
        assert_eq!(
            err,
            "env.quadrotor.target_height_m = 0: expected a number > 0"
        );
        let err = bad(QuadrotorConfig {
            reset_angle_rad: f64::NAN,
            ..d()
        });
        assert!(err.contains("quadrotor.reset_angle_rad = NaN"), "{err}");
        let err = bad(QuadrotorConfig {
            speed_range_frac: 1.5,
            ..d()
        });
        assert!(
            err.contains("speed_range_frac = 1.5: expected in (0, 1]"),
            "{err}"
        );
        let err = bad(QuadrotorConfig { substeps: 0, ..d() });
        assert!(
            err.contains("quadrotor.substeps = 0: expected at least 1"),
            "{err}"
        );
        assert!(d().validate().is_ok());
    }
}
