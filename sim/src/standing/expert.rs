//! [`StandingExpert`]: PD posture control toward the standing pose with torso-pitch
//! feedback, the expert of both standing envs.

use super::env::Standing;
use super::robot::Robot;
use crate::env::{Env, Expert};

/// Gains of [`StandingExpert`], in normalised action per unit error (the motor torque is
/// `gear × action`). Index 0, 1, 2 = hip (thigh), knee (leg), ankle (foot) of each leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceGains {
    /// Joint angle targets (rad), the same for both legs.
    pub target: [f64; 3],
    /// Torso pitch target θ* (rad).
    pub pitch_target: f64,
    /// Joint stiffness toward `target` (1/rad).
    pub kp: [f64; 3],
    /// Joint damping (s/rad).
    pub kd: [f64; 3],
    /// Torso pitch error feedback into each joint (1/rad).
    pub pitch: [f64; 3],
    /// Torso pitch rate feedback into each joint (s/rad).
    pub pitch_rate: [f64; 3],
}

impl BalanceGains {
    /// Gains for Hopper. Found by a seeded hill climb (150 proposals perturbing 1–3 entries,
    /// `ChaCha8Rng` seed 7) maximising standing fraction + mean length/1000 + mean
    /// return/1000 over 20 episodes (seeds 10 000..10 020) at reset noise 0.05; measured on
    /// the held-out seeds 0..100 by `sim/tests/standing.rs`.
    pub const HOPPER: BalanceGains = BalanceGains {
        target: [0.0162, 0.0025, 0.0047],
        pitch_target: -0.0344,
        kp: [1.6919, 2.2872, 5.5324],
        kd: [0.1482, 0.1809, 0.1285],
        pitch: [-0.7279, -0.1199, 0.0],
        pitch_rate: [-0.0657, -0.2001, -0.1135],
    };
    /// Gains for Walker (both legs alike), found by the same search as [`Self::HOPPER`],
    /// started from a forward lean (ankle target 0.1 rad) that puts the centre of mass over
    /// the feet.
    pub const WALKER: BalanceGains = BalanceGains {
        target: [0.0119, -0.1030, 0.0931],
        pitch_target: 0.1391,
        kp: [2.6064, 2.7293, 3.6933],
        kd: [0.1062, 0.1135, 0.0599],
        pitch: [-0.7374, -0.0805, 0.0],
        pitch_rate: [0.1144, 0.0974, -0.0247],
    };

    /// The default gains for `robot`.
    pub fn for_robot(robot: Robot) -> Self {
        match robot {
            Robot::Hopper => Self::HOPPER,
            Robot::Walker => Self::WALKER,
        }
    }
}

/// Balance controller for [`Standing`]: for motor `i` on joint `j` (kind `k` = hip, knee,
/// ankle), `a_i = clip(kp_k (q_j* − q_j) − kd_k q̇_j + pitch_k (θ − θ*) + pitch_rate_k θ̇)`
/// with `θ` the torso pitch, `q*` = [`BalanceGains::target`] and `θ* =`
/// [`BalanceGains::pitch_target`]. The pose it settles in is [`Robot::standing_pose`] (the
/// gravity load and the pitch feedback shift it from the targets). Reads `qpos` and `qvel`
/// from the simulator, so its action is a function of the env's state; keeps no memory.
#[derive(Debug, Clone)]
pub struct StandingExpert {
    robot: Robot,
    gains: BalanceGains,
}

impl StandingExpert {
    /// The expert for `env`'s robot with its default gains.
    pub fn for_env(env: &Standing) -> Self {
        Self::with_gains(env.robot(), BalanceGains::for_robot(env.robot()))
    }

    /// An expert with custom gains (for tuning).
    pub fn with_gains(robot: Robot, gains: BalanceGains) -> Self {
        Self { robot, gains }
    }

    /// The robot the expert was made for.
    pub fn robot(&self) -> Robot {
        self.robot
    }

    /// The gains in use.
    pub fn gains(&self) -> &BalanceGains {
        &self.gains
    }
}

impl Expert<Standing> for StandingExpert {
    /// # Panics
    /// If `env` runs another robot than the expert was made for, or `action_out` has the
    /// wrong length.
    fn act(&mut self, env: &Standing, _obs: &[f32], action_out: &mut [f32]) {
        assert_eq!(
            env.robot(),
            self.robot,
            "StandingExpert used on another robot"
        );
        assert_eq!(
            action_out.len(),
            env.spec().action_dim(),
            "action_out length"
        );
        let (q, v) = (&env.data().qpos, &env.data().qvel);
        let g = &self.gains;
        let (pitch_err, pitch_rate) = (q[2] - g.pitch_target, v[2]);
        for (i, a) in action_out.iter_mut().enumerate() {
            let (j, k) = (3 + i, i % 3);
            let u = g.kp[k] * (g.target[k] - q[j]) - g.kd[k] * v[j]
                + g.pitch[k] * pitch_err
                + g.pitch_rate[k] * pitch_rate;
            *a = u.clamp(-1.0, 1.0) as f32;
        }
    }
}
