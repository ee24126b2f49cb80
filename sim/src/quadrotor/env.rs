//! [`Quadrotor`]: hover stabilisation from a perturbed start.

use rand_chacha::ChaCha8Rng;

use super::config::QuadrotorConfig;
use super::model::{QuadrotorParams, STATE_DIM};
use crate::car::wrap_angle;
use crate::env::{check_state_with_steps, Env};
use crate::error::{ActionError, ConfigError, StateError};
use crate::rng::{env_rng, reseed, symmetric_uniform};
use crate::spec::{names, ActionScaling, ActionSpace, EnvSpec, StepInfo, TerminationMeaning};

/// Bounds past which the quadrotor has crashed or diverged (termination, failure).
const MAX_POSITION_ERROR_M: f64 = 5.0;
const MAX_TILT_RAD: f64 = 1.2;
const MAX_RATE_RADPS: f64 = 20.0;

/// Quadrotor hover task on the [`QuadrotorParams`] model.
///
/// - State (12, f64): position error to the target `(x, y, z)` (m, world, z up), velocity
///   (m/s), roll/pitch/yaw `(φ, θ, ψ)` (rad, ZYX), body rates `(p, q, r)` (rad/s). Full state
///   for [`Env::state_into`]: those 12 then the step counter.
/// - Action: 4 entries in `[−1, 1]` (clipped), rotor speed `Ω_i = Ω_hover (1 + f u_i)` with
///   `f = speed_range_frac`. Held for `control_period_s`, integrated by `substeps` RK4 steps.
/// - Observation: the 12 state entries as f32 (yaw wrapped to `[−π, π)`); goal `s* = 0`.
/// - Reward `exp(−cost) ∈ (0, 1]`, `cost = |e_p|² + 0.1 |v|² + φ² + θ² + 0.1 ψ² + 0.01 |ω|²
///   + 0.05 |u|²`: non-negative, so crashing early never pays.
/// - Termination (= **failure**): below the ground (`z < −target_height_m`), any position error
///   above 5 m, roll or pitch above 1.2 rad, a body rate above 20 rad/s, or a non-finite
///   state. Truncation at `max_episode_steps`.
/// - Reset: each entry uniform in `±reset_*` of [`QuadrotorConfig`].
#[derive(Debug, Clone)]
pub struct Quadrotor {
    spec: EnvSpec,
    params: QuadrotorParams,
    config: QuadrotorConfig,
    hover_radps: f64,
    state: [f64; STATE_DIM],
    steps: usize,
    rng: ChaCha8Rng,
}

impl Quadrotor {
    /// Builds the env a [`QuadrotorConfig`] describes, with the default (Luukkonen) model.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config.
    pub fn from_config(config: &QuadrotorConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let params = QuadrotorParams::default();
        let mut state_names = names(&[
            "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r",
        ]);
        let obs_names = state_names.clone();
        state_names.push("step".into());
        let spec = EnvSpec {
            name: "quadrotor".into(),
            obs_names,
            state_names,
            action_names: names(&["rotor1", "rotor2", "rotor3", "rotor4"]),
            action_space: ActionSpace::Continuous {
                low: vec![-1.0; 4],
                high: vec![1.0; 4],
            },
            action_scaling: vec![
                ActionScaling::new(
                    "rotor speed",
                    "rad/s",
                    params.hover_speed_radps(),
                    params.hover_speed_radps() * config.speed_range_frac,
                );
                4
            ],
            dt_s: config.control_period_s,
            max_episode_steps: config.max_episode_steps,
            goal_obs: vec![0.0; STATE_DIM],
            landscape_dims: (0, 1), // x, y
            termination: TerminationMeaning::Failure,
        };
        Ok(Self {
            spec,
            hover_radps: params.hover_speed_radps(),
            params,
            config: config.clone(),
            state: [0.0; STATE_DIM],
            steps: 0,
            rng: env_rng(0),
        })
    }

    /// The physical model.
    pub fn params(&self) -> &QuadrotorParams {
        &self.params
    }

    /// The config the env was built from.
    pub fn config(&self) -> &QuadrotorConfig {
        &self.config
    }

    /// The 12-entry physical state.
    pub fn physical_state(&self) -> [f64; STATE_DIM] {
        self.state
    }

    /// The state one control period after `state` under normalised action `u` (clipped):
    /// the env's transition without bookkeeping (used to linearise for LQR).
    pub fn transition(&self, state: &[f64; STATE_DIM], u: &[f64; 4]) -> [f64; STATE_DIM] {
        let f = self.config.speed_range_frac;
        let omega = u.map(|u| self.hover_radps * (1.0 + f * u.clamp(-1.0, 1.0)));
        let mut s = *state;
        let h = self.config.control_period_s / self.config.substeps as f64;
        self.params
            .integrate(&mut s, &omega, h, self.config.substeps);
        s
    }

    fn failed(&self) -> bool {
        let s = &self.state;
        !s.iter().all(|x| x.is_finite())
            || s[2] < -self.config.target_height_m
            || s[..3].iter().any(|x| x.abs() > MAX_POSITION_ERROR_M)
            || s[6].abs() > MAX_TILT_RAD
            || s[7].abs() > MAX_TILT_RAD
            || s[9..].iter().any(|x| x.abs() > MAX_RATE_RADPS)
    }

    fn write_obs(&self, obs_out: &mut [f32]) {
        let o: &mut [f32; STATE_DIM] = obs_out
            .try_into()
            .expect("Quadrotor obs_out must have 12 entries");
        for (o, s) in o.iter_mut().zip(&self.state) {
            *o = *s as f32;
        }
        o[8] = wrap_angle(self.state[8]) as f32;
    }
}

impl Env for Quadrotor {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]) {
        reseed(&mut self.rng, seed);
        let c = &self.config;
        let scales = [
            c.reset_position_m,
            c.reset_position_m,
            c.reset_position_m,
            c.reset_velocity_mps,
            c.reset_velocity_mps,
            c.reset_velocity_mps,
            c.reset_angle_rad,
            c.reset_angle_rad,
            c.reset_angle_rad,
            c.reset_rate_radps,
            c.reset_rate_radps,
            c.reset_rate_radps,
        ];
        for (s, scale) in self.state.iter_mut().zip(scales) {
            *s = symmetric_uniform(&mut self.rng, scale);
        }
        self.steps = 0;
        self.write_obs(obs_out);
    }

    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError> {
        self.spec.action_space.check(action)?;
        let u = [0, 1, 2, 3].map(|i| f64::from(action[i]).clamp(-1.0, 1.0));
        self.state = self.transition(&self.state, &u);
        self.steps += 1;
        let s = &self.state;
        let sq = |r: std::ops::Range<usize>| s[r].iter().map(|x| x * x).sum::<f64>();
        let yaw = wrap_angle(s[8]);
        let cost = sq(0..3)
            + 0.1 * sq(3..6)
            + s[6] * s[6]
            + s[7] * s[7]
            + 0.1 * yaw * yaw
            + 0.01 * sq(9..12)
            + 0.05 * u.iter().map(|x| x * x).sum::<f64>();
        let terminated = self.failed();
        let task_reward = if cost.is_finite() {
            (-cost).exp() as f32
        } else {
            0.0
        };
        self.write_obs(obs_out);
        Ok(StepInfo {
            task_reward,
            terminated,
            truncated: self.steps >= self.spec.max_episode_steps,
        })
    }

    fn observe_into(&self, obs_out: &mut [f32]) {
        self.write_obs(obs_out);
    }

    fn state_into(&self, out: &mut [f64]) {
        let o: &mut [f64; STATE_DIM + 1] = out.try_into().expect("Quadrotor state has 13 entries");
        o[..STATE_DIM].copy_from_slice(&self.state);
        o[STATE_DIM] = self.steps as f64;
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        let steps = check_state_with_steps(&self.spec, state)?;
        self.state.copy_from_slice(&state[..STATE_DIM]);
        self.steps = steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landscape_is_drawn_over_the_first_two_entries() {
        let env = Quadrotor::from_config(&QuadrotorConfig::default()).unwrap();
        assert_eq!(env.spec().landscape_dims, (0, 1));
        assert_eq!(env.spec().landscape_names(), ("x", "y"));
    }
}
