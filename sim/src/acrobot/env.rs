//! [`Acrobot`]: Gymnasium's Acrobot-v1, operation for operation.

use std::f64::consts::PI;

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use crate::env::{check_state_with_steps, Env};
use crate::error::{ActionError, StateError};
use crate::rk4::rk4_step;
use crate::rng::{env_rng, reseed};
use crate::spec::{names, ActionScaling, ActionSpace, EnvSpec, StepInfo, TerminationMeaning};

/// Link 1 mass (kg).
pub const LINK_MASS_1: f64 = 1.0;
/// Link 2 mass (kg).
pub const LINK_MASS_2: f64 = 1.0;
/// Link 1 length (m).
pub const LINK_LENGTH_1: f64 = 1.0;
/// Link 1 centre-of-mass position (m).
pub const LINK_COM_POS_1: f64 = 0.5;
/// Link 2 centre-of-mass position (m).
pub const LINK_COM_POS_2: f64 = 0.5;
/// Moment of inertia of each link about its centre of mass (kg m²).
pub const LINK_MOI: f64 = 1.0;
/// Gravity (m/s²).
pub const GRAVITY: f64 = 9.8;
/// Integration step = control period (s).
pub const DT_S: f64 = 0.2;
/// Bound on θ̇1 (rad/s).
pub const MAX_VEL_1: f64 = 4.0 * PI;
/// Bound on θ̇2 (rad/s).
pub const MAX_VEL_2: f64 = 9.0 * PI;
/// Torque of each discrete action (N m).
pub const AVAIL_TORQUE: [f64; 3] = [-1.0, 0.0, 1.0];
/// Time limit (steps), as `gymnasium.make("Acrobot-v1")`.
pub const MAX_EPISODE_STEPS: usize = 500;

/// Gymnasium 1.4 `Acrobot-v1` ("book" dynamics), reproduced to float64 rounding.
///
/// - State `[θ1, θ2, θ̇1, θ̇2]`: θ1 = 0 hangs down, θ2 relative to link 1. Full state for
///   [`Env::state_into`]: those four then the step counter.
/// - Action: one `f32` holding the index 0, 1, 2 → torque −1, 0, +1 N m on the middle joint.
/// - One RK4 step over `dt = 0.2 s` (the structure of Gymnasium's `rk4` helper), then angles
///   wrapped into `[−π, π]`, `θ̇1` clipped to ±4π, `θ̇2` to ±9π.
/// - Observation `[cos θ1, sin θ1, cos θ2, sin θ2, θ̇1, θ̇2]` (f32).
/// - Termination (= **success**): `−cos θ1 − cos(θ1 + θ2) > 1`. Reward −1 per step, 0 on the
///   terminating step: ending early is the goal, so the reward cannot be gamed by it.
///   Truncation at 500 steps.
/// - Reset: each state entry `U(−0.1, 0.1)` rounded to f32 (as Gymnasium stores it). The RNG
///   is a `ChaCha8Rng`, not NumPy's, so the draws differ from Gymnasium's for the same seed.
#[derive(Debug, Clone)]
pub struct Acrobot {
    spec: EnvSpec,
    state: [f64; 4],
    steps: usize,
    rng: ChaCha8Rng,
}

impl Default for Acrobot {
    fn default() -> Self {
        Self::new()
    }
}

impl Acrobot {
    /// An Acrobot at rest hanging down (call [`Env::reset`] to draw a start state).
    pub fn new() -> Self {
        let spec = EnvSpec {
            name: "acrobot".into(),
            obs_names: names(&[
                "cos_theta1",
                "sin_theta1",
                "cos_theta2",
                "sin_theta2",
                "dtheta1",
                "dtheta2",
            ]),
            state_names: names(&["theta1", "theta2", "dtheta1", "dtheta2", "step"]),
            action_names: names(&["torque_index"]),
            action_space: ActionSpace::Discrete { n: 3 },
            // Index 0, 1, 2: torque AVAIL_TORQUE = −1, 0, +1.
            action_scaling: vec![ActionScaling::new("torque", "N m", AVAIL_TORQUE[0], 1.0)],
            dt_s: DT_S,
            max_episode_steps: MAX_EPISODE_STEPS,
            goal_obs: vec![-1.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            landscape_dims: (1, 3), // sin_theta1, sin_theta2
            termination: TerminationMeaning::Success,
        };
        Self {
            spec,
            state: [0.0; 4],
            steps: 0,
            rng: env_rng(0),
        }
    }

    /// The physical state `[θ1, θ2, θ̇1, θ̇2]`.
    pub fn physical_state(&self) -> [f64; 4] {
        self.state
    }

    /// Steps taken in the current episode.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// Height of the tip above the pivot in link lengths: `−cos θ1 − cos(θ1 + θ2)`.
    pub fn tip_height(state: &[f64; 4]) -> f64 {
        -state[0].cos() - (state[1] + state[0]).cos()
    }

    /// The next physical state from `state` under `torque` (N m): RK4, wrap, bound.
    pub fn next_state(state: &[f64; 4], torque: f64) -> [f64; 4] {
        let y0 = [state[0], state[1], state[2], state[3], torque];
        let dt = DT_S - 0.0;
        let y = rk4_step(&y0, dt, dsdt);
        let mut ns = [y[0], y[1], y[2], y[3]];
        ns[0] = wrap(ns[0], -PI, PI);
        ns[1] = wrap(ns[1], -PI, PI);
        ns[2] = bound(ns[2], -MAX_VEL_1, MAX_VEL_1);
        ns[3] = bound(ns[3], -MAX_VEL_2, MAX_VEL_2);
        ns
    }

    fn write_obs(&self, obs_out: &mut [f32]) {
        let s = &self.state;
        let o: &mut [f32; 6] = obs_out
            .try_into()
            .expect("Acrobot obs_out must have 6 entries");
        *o = [
            s[0].cos() as f32,
            s[0].sin() as f32,
            s[1].cos() as f32,
            s[1].sin() as f32,
            s[2] as f32,
            s[3] as f32,
        ];
    }
}

/// Gymnasium's `_dsdt` (book variant), same operation order. `y = [θ1, θ2, θ̇1, θ̇2, τ]`.
fn dsdt(y: &[f64; 5]) -> [f64; 5] {
    let (m1, m2, l1, lc1, lc2) = (
        LINK_MASS_1,
        LINK_MASS_2,
        LINK_LENGTH_1,
        LINK_COM_POS_1,
        LINK_COM_POS_2,
    );
    let (i1, i2, g) = (LINK_MOI, LINK_MOI, GRAVITY);
    let a = y[4];
    let (theta1, theta2, dtheta1, dtheta2) = (y[0], y[1], y[2], y[3]);
    let d1 =
        m1 * (lc1 * lc1) + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * theta2.cos()) + i1 + i2;
    let d2 = m2 * (lc2 * lc2 + l1 * lc2 * theta2.cos()) + i2;
    let phi2 = m2 * lc2 * g * (theta1 + theta2 - PI / 2.0).cos();
    let phi1 = -m2 * l1 * lc2 * (dtheta2 * dtheta2) * theta2.sin()
        - 2.0 * m2 * l1 * lc2 * dtheta2 * dtheta1 * theta2.sin()
        + (m1 * lc1 + m2 * l1) * g * (theta1 - PI / 2.0).cos()
        + phi2;
    let ddtheta2 = (a + d2 / d1 * phi1 - m2 * l1 * lc2 * (dtheta1 * dtheta1) * theta2.sin() - phi2)
        / (m2 * (lc2 * lc2) + i2 - (d2 * d2) / d1);
    let ddtheta1 = -(d2 * ddtheta2 + phi1) / d1;
    [dtheta1, dtheta2, ddtheta1, ddtheta2, 0.0]
}

/// Gymnasium's `bound`: `min(max(x, m), big_m)` (Python's min/max, not `f64::clamp`, which
/// would differ on NaN).
#[allow(clippy::manual_clamp)]
fn bound(x: f64, m: f64, big_m: f64) -> f64 {
    x.max(m).min(big_m)
}

/// Gymnasium's `wrap`: add or subtract the range until `x` lies in `[m, big_m]`.
fn wrap(mut x: f64, m: f64, big_m: f64) -> f64 {
    let diff = big_m - m;
    while x > big_m {
        x -= diff;
    }
    while x < m {
        x += diff;
    }
    x
}

impl Env for Acrobot {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]) {
        reseed(&mut self.rng, seed);
        for s in &mut self.state {
            let u: f64 = self.rng.random();
            *s = f64::from((-0.1 + 0.2 * u) as f32);
        }
        self.steps = 0;
        self.write_obs(obs_out);
    }

    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError> {
        self.spec.action_space.check(action)?;
        let torque = AVAIL_TORQUE[action[0] as usize];
        self.state = Self::next_state(&self.state, torque);
        self.steps += 1;
        let terminated = Self::tip_height(&self.state) > 1.0;
        self.write_obs(obs_out);
        Ok(StepInfo {
            task_reward: if terminated { 0.0 } else { -1.0 },
            terminated,
            truncated: self.steps >= MAX_EPISODE_STEPS,
        })
    }

    fn observe_into(&self, obs_out: &mut [f32]) {
        self.write_obs(obs_out);
    }

    fn state_into(&self, out: &mut [f64]) {
        let o: &mut [f64; 5] = out.try_into().expect("Acrobot state has 5 entries");
        *o = [
            self.state[0],
            self.state[1],
            self.state[2],
            self.state[3],
            self.steps as f64,
        ];
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        let steps = check_state_with_steps(&self.spec, state)?;
        self.state = [state[0], state[1], state[2], state[3]];
        self.steps = steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landscape_is_drawn_over_the_two_sines() {
        let env = Acrobot::new();
        assert_eq!(env.spec().landscape_names(), ("sin_theta1", "sin_theta2"));
    }
}
