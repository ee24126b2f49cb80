//! [`Standing`]: stay upright in the standing pose, on Gymnasium's Hopper-v5 or Walker2d-v5
//! model.

use std::sync::Arc;

use rand_chacha::ChaCha8Rng;

use super::config::StandingConfig;
use super::robot::Robot;
use crate::env::{check_state_with_steps, Env};
use crate::error::{ActionError, ConfigError, StateError};
use crate::physics::{forward, step_n, Data, Model};
use crate::rng::{env_rng, reseed, symmetric_uniform};
use crate::spec::{ActionScaling, ActionSpace, EnvSpec, StepInfo, TerminationMeaning};

/// Physics steps per control step (Gymnasium's `frame_skip`): `dt = 4 × 0.002 s = 0.008 s`.
pub const FRAME_SKIP: usize = 4;

/// Observation velocities are clipped to `±VEL_CLIP` (Gymnasium: 10).
const VEL_CLIP: f64 = 10.0;

/// Largest `nq` of the two models (Walker2d), for stack buffers.
const MAX_NQ: usize = 9;

/// A standing task (`hopper-standing`, `walker-standing`): from a perturbed start, stay
/// upright in the [`Robot::standing_pose`] for 1000 control steps.
///
/// Everything but the task matches Gymnasium's Hopper-v5 / Walker2d-v5, so a policy trained
/// here runs unchanged there:
/// - Observation (f32): `qpos[1..]` (torso height, torso pitch, joint angles), then `qvel`
///   clipped to `±10`: 11 entries for Hopper, 17 for Walker.
/// - Action: `Box(−1, 1)`, one entry per motor (Hopper thigh, leg, foot; Walker right then
///   left thigh, leg, foot); values outside are clipped to the box (as MuJoCo's `ctrlrange`
///   does), torque = gear × action. Held for [`FRAME_SKIP`] = 4 RK4 steps of 0.002 s:
///   `dt_s = 0.008`.
/// - Reset: the model's default pose at rest, then `qpos += U(−ε, ε)` per entry, then
///   `qvel += U(−ε, ε)` per entry (drawn in that order from the env's `ChaCha8Rng`), then a
///   `forward` pass, as Gymnasium does; `ε = reset_noise` (default 0.05, ten times Gymnasium's
///   5e-3; doing nothing falls from either, within 81 steps on average at 0.05 and 148 at
///   5e-3 for Hopper, 79 and 117 for Walker).
/// - Reward: `exp(−cost) ∈ (0, 1]` while healthy and `0` on the step that ends it, with
///   `cost` the weighted squared posture error (torso height, torso pitch, joint angles from
///   the standing pose), squared clipped velocities and squared clipped action (weights in
///   [`StandingConfig`]). Non-negative, so ending early never pays.
/// - Termination (= **failure**): Gymnasium's healthy condition no longer holds
///   ([`Robot::healthy`]). Truncation at `max_episode_steps` (1000).
/// - Goal `s*`: the standing pose with zero velocity.
/// - Full state for [`Env::state_into`]: `qpos` (x included), `qvel`, step counter. Each
///   control step starts the constraint solver cold (no warm start carried over), so the
///   next step is a function of this state and the action alone; the solver converges to
///   its tolerance either way.
#[derive(Debug, Clone)]
pub struct Standing {
    spec: EnvSpec,
    robot: Robot,
    config: StandingConfig,
    model: Arc<Model>,
    data: Data,
    steps: usize,
    rng: ChaCha8Rng,
}

impl Standing {
    /// `hopper-standing` with the options of `[env.hopper]`.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config.
    ///
    /// # Examples
    /// ```
    /// use llpm_sim::{Env, Standing, StandingConfig, StandingExpert, Expert};
    /// let mut env = Standing::hopper(&StandingConfig::default())?;
    /// let mut expert = StandingExpert::for_env(&env);
    /// let (mut obs, mut act) = (vec![0.0f32; 11], vec![0.0f32; 3]);
    /// env.reset(Some(3), &mut obs);
    /// for _ in 0..100 {
    ///     expert.act(&env, &obs, &mut act);
    ///     let info = env.step(&act, &mut obs)?;
    ///     assert!(!info.terminated && info.task_reward > 0.0);
    /// }
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    pub fn hopper(config: &StandingConfig) -> Result<Self, ConfigError> {
        Self::from_config(Robot::Hopper, config)
    }

    /// `walker-standing` with the options of `[env.walker]`.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config.
    pub fn walker(config: &StandingConfig) -> Result<Self, ConfigError> {
        Self::from_config(Robot::Walker, config)
    }

    /// The standing task on `robot` with the options of its table (`[env.hopper]` or
    /// `[env.walker]`).
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config.
    pub fn from_config(robot: Robot, config: &StandingConfig) -> Result<Self, ConfigError> {
        config.validate(robot)?;
        let model = robot.model();
        let joint = |j: usize| model.joints[j].name.clone();
        let (nq, nu) = (model.nq(), model.nu());
        let mut obs_names: Vec<String> = (1..nq).map(|j| format!("qpos.{}", joint(j))).collect();
        obs_names.extend((0..nq).map(|j| format!("qvel.{}", joint(j))));
        let mut state_names: Vec<String> = (0..nq).map(|j| format!("qpos.{}", joint(j))).collect();
        state_names.extend((0..nq).map(|j| format!("qvel.{}", joint(j))));
        state_names.push("step".into());
        let action_names = model
            .actuators
            .iter()
            .map(|a| model.joints[a.joint].name.clone())
            .collect();
        let mut goal_obs = vec![0.0f32; 2 * nq - 1];
        for (g, p) in goal_obs.iter_mut().zip(robot.standing_pose()) {
            *g = *p as f32;
        }
        let spec = EnvSpec {
            name: robot.env_name().as_str().into(),
            obs_names,
            state_names,
            action_names,
            action_space: ActionSpace::Continuous {
                low: vec![-1.0; nu],
                high: vec![1.0; nu],
            },
            action_scaling: model
                .actuators
                .iter()
                .map(|a| ActionScaling::new("torque", "N m", 0.0, a.gear))
                .collect(),
            dt_s: FRAME_SKIP as f64 * model.opt.timestep_s,
            max_episode_steps: config.max_episode_steps,
            goal_obs,
            landscape_dims: (0, 1), // torso height, torso pitch
            termination: TerminationMeaning::Failure,
        };
        let data = Data::new(&model);
        Ok(Self {
            spec,
            robot,
            config: config.clone(),
            model: Arc::new(model),
            data,
            steps: 0,
            rng: env_rng(0),
        })
    }

    /// Which model this env runs.
    pub fn robot(&self) -> Robot {
        self.robot
    }

    /// The physics model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The physics state (`qpos`, `qvel`, the last `ctrl`), for experts and diagnostics.
    pub fn data(&self) -> &Data {
        &self.data
    }

    /// Control steps taken in this episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The reset noise ε in use.
    pub fn reset_noise(&self) -> f64 {
        self.config.reset_noise
    }

    /// Whether Gymnasium's healthy condition holds in the current state.
    pub fn is_healthy(&self) -> bool {
        self.robot.healthy(&self.data.qpos, &self.data.qvel)
    }

    /// The task cost of the current state under `action` (already clipped): weighted squared
    /// posture error, velocity and control. The reward is `exp(−cost)`.
    fn cost(&self, action: &[f64]) -> f64 {
        let c = &self.config;
        let (q, pose) = (&self.data.qpos[1..], self.robot.standing_pose());
        let sq = |a: f64, b: f64| (a - b) * (a - b);
        let joints: f64 = q[2..].iter().zip(&pose[2..]).map(|(a, b)| sq(*a, *b)).sum();
        let vel: f64 = self
            .data
            .qvel
            .iter()
            .map(|v| v.clamp(-VEL_CLIP, VEL_CLIP).powi(2))
            .sum();
        let ctrl: f64 = action.iter().map(|u| u * u).sum();
        c.height_weight * sq(q[0], pose[0])
            + c.angle_weight * sq(q[1], pose[1])
            + c.joint_weight * joints
            + c.velocity_weight * vel
            + c.ctrl_weight * ctrl
    }

    /// Drops the constraint solver's warm start (through the public reset, keeping the
    /// state), so a control step depends on `(qpos, qvel, action)` only.
    fn start_solver_cold(&mut self) {
        let nq = self.model.nq();
        let (mut q, mut v) = ([0.0; MAX_NQ], [0.0; MAX_NQ]);
        q[..nq].copy_from_slice(&self.data.qpos);
        v[..nq].copy_from_slice(&self.data.qvel);
        let time = self.data.time;
        self.data.reset(&self.model);
        self.data.qpos.copy_from_slice(&q[..nq]);
        self.data.qvel.copy_from_slice(&v[..nq]);
        self.data.time = time;
    }

    fn write_obs(&self, obs_out: &mut [f32]) {
        let nq = self.model.nq();
        assert_eq!(
            obs_out.len(),
            self.spec.obs_dim(),
            "{} obs_out length",
            self.spec.name
        );
        let (pos, vel) = obs_out.split_at_mut(nq - 1);
        for (o, q) in pos.iter_mut().zip(&self.data.qpos[1..]) {
            *o = *q as f32;
        }
        for (o, v) in vel.iter_mut().zip(&self.data.qvel) {
            *o = v.clamp(-VEL_CLIP, VEL_CLIP) as f32;
        }
    }
}

impl Env for Standing {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]) {
        reseed(&mut self.rng, seed);
        let eps = self.config.reset_noise;
        self.data.reset(&self.model);
        for q in self.data.qpos.iter_mut() {
            *q += symmetric_uniform(&mut self.rng, eps);
        }
        for v in self.data.qvel.iter_mut() {
            *v += symmetric_uniform(&mut self.rng, eps);
        }
        forward(&self.model, &mut self.data);
        self.steps = 0;
        self.write_obs(obs_out);
    }

    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError> {
        self.spec.action_space.check(action)?;
        self.start_solver_cold();
        let mut u = [0.0; MAX_NQ];
        let nu = action.len();
        for (u, a) in u.iter_mut().zip(action) {
            *u = f64::from(*a).clamp(-1.0, 1.0);
        }
        self.data.ctrl.copy_from_slice(&u[..nu]);
        step_n(&self.model, &mut self.data, FRAME_SKIP);
        self.steps += 1;
        let healthy = self.is_healthy();
        let task_reward = if healthy {
            (-self.cost(&u[..nu])).exp() as f32
        } else {
            0.0
        };
        self.write_obs(obs_out);
        Ok(StepInfo {
            task_reward,
            terminated: !healthy,
            truncated: self.steps >= self.spec.max_episode_steps,
        })
    }

    fn observe_into(&self, obs_out: &mut [f32]) {
        self.write_obs(obs_out);
    }

    fn state_into(&self, out: &mut [f64]) {
        let nq = self.model.nq();
        assert_eq!(
            out.len(),
            self.spec.state_dim(),
            "{} state length",
            self.spec.name
        );
        out[..nq].copy_from_slice(&self.data.qpos);
        out[nq..2 * nq].copy_from_slice(&self.data.qvel);
        out[2 * nq] = self.steps as f64;
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        let steps = check_state_with_steps(&self.spec, state)?;
        let nq = self.model.nq();
        self.data.qpos.copy_from_slice(&state[..nq]);
        self.data.qvel.copy_from_slice(&state[nq..2 * nq]);
        self.steps = steps;
        forward(&self.model, &mut self.data);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landscape_is_drawn_over_the_first_two_entries() {
        for robot in [Robot::Hopper, Robot::Walker] {
            let env = Standing::from_config(robot, &StandingConfig::default()).unwrap();
            assert_eq!(env.spec().landscape_dims, (0, 1));
            // Torso height and torso pitch.
            assert_eq!(env.spec().landscape_names(), ("qpos.rootz", "qpos.rooty"));
        }
    }
}
