//! Car parameters: the `[env.car]` table ([`CarConfig`]) and the two parameter sets
//! ([`CarParams::sim`], [`CarParams::hardware`]).

use serde::{Deserialize, Serialize};

use super::paths::PathName;
use crate::error::ConfigError;

/// Which vehicle parameter set to use.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CarParamSet {
    /// Full-size car as in PythonRobotics ([`CarParams::sim`]).
    #[default]
    Sim,
    /// Small robot car ([`CarParams::hardware`]).
    Hardware,
}

/// Car path tracking options: the `[env.car]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CarConfig {
    /// Vehicle parameter set: `sim` or `hardware`.
    pub params: CarParamSet,
    /// Target path: `pythonrobotics`, `path-i` or `path-ii`.
    pub path: PathName,
    /// Standard deviation of Gaussian noise added to each observation entry
    /// `(V_t − v [m/s], θ_e [rad], d_e [m], v [m/s])`; zero = none.
    pub obs_noise_std: [f64; 4],
    /// Actuation delay in control periods: the action applied is the one given this many
    /// steps earlier (zeros at the start of an episode). At most 16.
    pub delay_steps: usize,
    /// Actuation delay within a control period (s): for this long after each command the
    /// previous one still acts (with `delay_steps`, the one applied before). A multiple of the
    /// integration sub-step `Δt / substeps` (0.1 s for `hardware`), below `Δt`.
    #[serde(skip_serializing_if = "is_zero")]
    pub delay_s: f64,
    /// Added to the commanded acceleration (m/s²) before the actuator limit.
    pub accel_bias_mps2: f64,
    /// Added to the commanded steering angle (rad) before the steering limit.
    pub steer_bias_rad: f64,
    /// Overrides the parameter set's target speed `V_t` (m/s) when set.
    pub target_speed_mps: Option<f64>,
    /// Start every episode at this speed (m/s; 0: from rest) instead of one drawn from
    /// `U(0, V_t)` (the lateral offset and heading error are drawn as before).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_speed_mps: Option<f64>,
}

impl Default for CarConfig {
    fn default() -> Self {
        Self {
            params: CarParamSet::Sim,
            path: PathName::Pythonrobotics,
            obs_noise_std: [0.0; 4],
            delay_steps: 0,
            delay_s: 0.0,
            accel_bias_mps2: 0.0,
            steer_bias_rad: 0.0,
            target_speed_mps: None,
            start_speed_mps: None,
        }
    }
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

impl CarConfig {
    /// Integration sub-steps of [`CarConfig::delay_s`] (checked by [`CarConfig::validate`]).
    pub fn delay_substeps(&self) -> usize {
        let p = CarParams::from_config(self);
        let h = p.dt_s / p.substeps as f64;
        (self.delay_s / h).round() as usize
    }
}

/// Largest supported [`CarConfig::delay_steps`].
pub const MAX_DELAY_STEPS: usize = 16;

impl CarConfig {
    /// Checks ranges.
    ///
    /// # Errors
    /// [`ConfigError::Field`] naming the bad key.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ConfigError::check_fields(
            &[("car.delay_steps", self.delay_steps)],
            |v| v <= MAX_DELAY_STEPS,
            "at most 16",
        )?;
        if self
            .obs_noise_std
            .iter()
            .any(|s| !s.is_finite() || *s < 0.0)
        {
            return Err(ConfigError::Field {
                field: "car.obs_noise_std",
                value: format!("{:?}", self.obs_noise_std),
                expected: "finite values >= 0",
            });
        }
        ConfigError::check_fields(
            &[
                ("car.accel_bias_mps2", self.accel_bias_mps2),
                ("car.steer_bias_rad", self.steer_bias_rad),
            ],
            f64::is_finite,
            "a finite number",
        )?;
        let p = CarParams::from_config(self);
        let h = p.dt_s / p.substeps as f64;
        let lag = self.delay_s / h;
        if !(self.delay_s.is_finite()
            && self.delay_s >= 0.0
            && self.delay_s < p.dt_s
            && (lag - lag.round()).abs() < 1e-6)
        {
            return Err(ConfigError::Field {
                field: "car.delay_s",
                value: self.delay_s.to_string(),
                expected: "a multiple of the sub-step dt / substeps (0.1 s for `hardware`) below dt (longer delays: delay_steps)",
            });
        }
        if let Some(v) = self.start_speed_mps {
            ConfigError::check_fields(
                &[("car.start_speed_mps", v)],
                |v| v.is_finite() && (0.0..=p.max_speed_mps).contains(&v),
                "a speed from 0 to the car's speed limit",
            )?;
        }
        match self.target_speed_mps {
            Some(v) => ConfigError::check_fields(
                &[("car.target_speed_mps", v)],
                |v| v.is_finite() && v > 0.0,
                "a speed > 0",
            ),
            None => Ok(()),
        }
    }
}

/// Numeric vehicle, task and reset parameters of the car env.
#[derive(Debug, Clone, PartialEq)]
pub struct CarParams {
    /// Control period `Δt` (s).
    pub dt_s: f64,
    /// Euler sub-steps of the bicycle model per control period.
    pub substeps: usize,
    /// Wheelbase `L` (m), rear axle to front axle.
    pub wheelbase_m: f64,
    /// Steering limit (rad); action `δ = ±1` maps to `±max_steer_rad`.
    pub max_steer_rad: f64,
    /// Acceleration limit (m/s²); action `a = ±1` maps to `±max_accel_mps2`.
    pub max_accel_mps2: f64,
    /// Speed limit (m/s); speed is kept in `[0, max_speed_mps]` (no reversing).
    pub max_speed_mps: f64,
    /// Target speed `V_t` (m/s).
    pub target_speed_mps: f64,
    /// The car has left the track when `|d_e|` exceeds this (m): termination (failure).
    pub track_half_width_m: f64,
    /// Path sampling step for projection (m).
    pub path_ds_m: f64,
    /// Reset: lateral offset drawn from `U(−x, x)` (m).
    pub reset_lateral_m: f64,
    /// Reset: heading error drawn from `U(−x, x)` (rad).
    pub reset_heading_rad: f64,
    /// Reward scale of lateral error (m): cost term `(d_e / x)²`.
    pub reward_lateral_m: f64,
    /// Reward scale of heading error (rad): cost term `(θ_e / x)²`.
    pub reward_heading_rad: f64,
    /// Reward weight of the squared normalised action `(a² + δ²)`.
    pub reward_action_weight: f64,
    /// Reward weight of lateness: each step loses this times the share of the nominal advance
    /// `V_t Δt` it did not make, `(1 − min(progress, 1))`, so that a step stood still costs
    /// this much and arriving late costs about this much per period late.
    pub reward_late_weight: f64,
}

impl CarParams {
    /// Full-size car of PythonRobotics' Stanley example: `L = 2.9 m`, `δ ≤ 30°`,
    /// `Δt = 0.1 s` (one Euler step, exactly PythonRobotics' `State.update`),
    /// `V_t = 30 km/h`; here also `|a| ≤ 3 m/s²`, `v ≤ 20 m/s`, track half-width 2 m.
    pub fn sim() -> Self {
        Self {
            dt_s: 0.1,
            substeps: 1,
            wheelbase_m: 2.9,
            max_steer_rad: 30f64.to_radians(),
            max_accel_mps2: 3.0,
            max_speed_mps: 20.0,
            target_speed_mps: 30.0 / 3.6,
            track_half_width_m: 2.0,
            path_ds_m: 0.1,
            reset_lateral_m: 0.5,
            reset_heading_rad: 0.2,
            reward_lateral_m: 0.5,
            reward_heading_rad: 0.3,
            reward_action_weight: 0.1,
            reward_late_weight: 1.0,
        }
    }

    /// Small robot car (1/10-scale class): `Δt = 0.5 s` (5 Euler sub-steps of 0.1 s),
    /// `V_t = 0.3 m/s`, `L = 0.26 m`, `δ ≤ 0.45 rad`, `|a| ≤ 0.5 m/s²`, `v ≤ 0.8 m/s`,
    /// track half-width 0.3 m.
    pub fn hardware() -> Self {
        Self {
            dt_s: 0.5,
            substeps: 5,
            wheelbase_m: 0.26,
            max_steer_rad: 0.45,
            max_accel_mps2: 0.5,
            max_speed_mps: 0.8,
            target_speed_mps: 0.3,
            track_half_width_m: 0.3,
            path_ds_m: 0.01,
            reset_lateral_m: 0.05,
            reset_heading_rad: 0.15,
            reward_lateral_m: 0.05,
            reward_heading_rad: 0.3,
            reward_action_weight: 0.1,
            reward_late_weight: 1.0,
        }
    }

    /// The parameters a config selects (set plus overrides).
    pub fn from_config(config: &CarConfig) -> Self {
        let mut p = match config.params {
            CarParamSet::Sim => Self::sim(),
            CarParamSet::Hardware => Self::hardware(),
        };
        if let Some(v) = config.target_speed_mps {
            p.target_speed_mps = v;
        }
        p
    }
}
