//! [`Robot`]: which Gymnasium model a standing env runs, its healthy conditions and its
//! standing pose `s*`.

use crate::config::EnvName;
use crate::physics::Model;

/// Hopper standing pose: `qpos[1..]` = torso height (m), torso pitch (rad), thigh, leg, foot
/// joint angles (rad). The pose [`crate::StandingExpert`] holds from a noise-free reset
/// (mean over control steps 500–1000; the hopper comes to rest there): measured by the test
/// `standing_pose_is_the_pose_the_expert_holds`. Nearly qpos0 after the drop onto the foot:
/// straight leg, torso upright.
const HOPPER_POSE: [f64; 5] = [1.207540, 0.000016, 0.000019, 0.000012, 0.004699];

/// Walker standing pose: `qpos[1..]` = torso height, torso pitch, then right thigh, leg, foot
/// and left thigh, leg, foot joint angles: the mean pose [`crate::StandingExpert`] holds from
/// a noise-free reset (steps 500–1000), around which it keeps a small limit cycle
/// (|q̇| < 0.1 rad/s). Torso upright, knees bent by 0.1 rad, ankles flexed by 0.1 rad so the
/// centre of mass sits over the middle of the feet rather than over the heels.
const WALKER_POSE: [f64; 8] = [
    1.205756, 0.000424, 0.003023, -0.099292, 0.102123, 0.003023, -0.099292, 0.102123,
];

/// The articulated body of a standing env.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Robot {
    /// Gymnasium's `hopper.xml` (Hopper-v5): nq = nv = 6, 3 motors of gear 200.
    Hopper,
    /// Gymnasium's `walker2d_v5.xml` (Walker2d-v5): nq = nv = 9, 6 motors of gear 100.
    Walker,
}

impl Robot {
    /// The env's name on the command line.
    pub fn env_name(self) -> EnvName {
        match self {
            Robot::Hopper => EnvName::HopperStanding,
            Robot::Walker => EnvName::WalkerStanding,
        }
    }

    /// The compiled MJCF model (embedded Gymnasium file).
    pub fn model(self) -> Model {
        match self {
            Robot::Hopper => Model::hopper(),
            Robot::Walker => Model::walker2d(),
        }
    }

    /// The standing pose `qpos[1..]` (torso height, torso pitch, joint angles), the posture
    /// the task rewards and the expert holds; `s*` is this pose with zero velocity.
    pub fn standing_pose(self) -> &'static [f64] {
        match self {
            Robot::Hopper => &HOPPER_POSE,
            Robot::Walker => &WALKER_POSE,
        }
    }

    /// Gymnasium's healthy condition (strict inequalities), plus a finite state.
    ///
    /// - Hopper-v5: every entry of `(qpos[2..], qvel)` in `(−100, 100)`, torso height
    ///   `qpos[1] > 0.7`, torso pitch `|qpos[2]| < 0.2`.
    /// - Walker2d-v5: `0.8 < qpos[1] < 2.0` and `|qpos[2]| < 1.0`.
    pub fn healthy(self, qpos: &[f64], qvel: &[f64]) -> bool {
        let (z, angle) = (qpos[1], qpos[2]);
        let finite = qpos.iter().chain(qvel).all(|x| x.is_finite());
        finite
            && match self {
                Robot::Hopper => {
                    qpos[2..].iter().chain(qvel).all(|x| x.abs() < 100.0)
                        && z > 0.7
                        && angle.abs() < 0.2
                }
                Robot::Walker => z > 0.8 && z < 2.0 && angle.abs() < 1.0,
            }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn healthy_conditions_follow_gymnasium() {
        let mut q = [0.0, 1.25, 0.0, 0.0, 0.0, 0.0];
        let mut v = [0.0; 6];
        assert!(Robot::Hopper.healthy(&q, &v));
        q[1] = 0.7;
        assert!(!Robot::Hopper.healthy(&q, &v));
        q[1] = 1.25;
        q[2] = -0.2;
        assert!(!Robot::Hopper.healthy(&q, &v));
        q[2] = 0.0;
        v[5] = 100.0;
        assert!(!Robot::Hopper.healthy(&q, &v));
        v[5] = f64::NAN;
        assert!(!Robot::Hopper.healthy(&q, &v));
        let mut q = [0.0, 1.25, 0.9, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0];
        let v = [500.0; 9];
        assert!(Robot::Walker.healthy(&q, &v));
        q[2] = 1.0;
        assert!(!Robot::Walker.healthy(&q, &v));
        q[2] = 0.0;
        q[1] = 2.0;
        assert!(!Robot::Walker.healthy(&q, &v));
        q[1] = 0.8;
        assert!(!Robot::Walker.healthy(&q, &v));
    }
}
