//! The quadrotor in an oblique view: world `(x, y, z)` drawn at `(x + k y cos α, z + k y sin α)`
//! (`k = ½`, `α = 30°`: depth y recedes up and to the right), with the ground grid, the
//! drone's shadow, the hover target, and the drone at its position and attitude (its four
//! arms rotated by roll, pitch and yaw; the front rotor, on body +x, in the accent colour).
//! The drone is drawn at twice its size.

use super::color;
use super::renderer::{Draw, Pen};
use crate::quadrotor::Quadrotor;

/// Depth scale and angle of the oblique projection.
const DEPTH_SCALE: f64 = 0.5;
const DEPTH_ANGLE_RAD: f64 = std::f64::consts::PI / 6.0;
/// The drone is drawn this many times its size, so that it reads at a few metres' view.
const DRONE_SCALE: f64 = 2.0;
/// Half-extent of the ground grid along x and y (m).
const GRID_M: f64 = 3.0;

/// The picture point of world point `p` (m, z up).
fn project(p: [f64; 3]) -> [f64; 2] {
    let (s, c) = DEPTH_ANGLE_RAD.sin_cos();
    [p[0] + DEPTH_SCALE * p[1] * c, p[2] + DEPTH_SCALE * p[1] * s]
}

/// The body axes `x, y, z` in world coordinates for ZYX Euler angles (roll φ, pitch θ, yaw ψ):
/// the columns of `Rz(ψ) Ry(θ) Rx(φ)`.
fn body_axes(roll: f64, pitch: f64, yaw: f64) -> [[f64; 3]; 3] {
    let (sf, cf) = roll.sin_cos();
    let (st, ct) = pitch.sin_cos();
    let (sp, cp) = yaw.sin_cos();
    [
        [cp * ct, sp * ct, -st],
        [cp * st * sf - sp * cf, sp * st * sf + cp * cf, ct * sf],
        [cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf],
    ]
}

impl Draw for Quadrotor {
    /// The ground grid, and up to 2.5 m above the target.
    fn camera(&self) -> ([f64; 2], [f64; 2]) {
        let h = self.config().target_height_m;
        let (s, c) = DEPTH_ANGLE_RAD.sin_cos();
        let depth = DEPTH_SCALE * GRID_M;
        (
            [-GRID_M - depth * c, (h - 3.0).min(-depth * s)],
            [GRID_M + depth * c, h + 2.5],
        )
    }

    fn draw(&self, pen: &mut Pen<'_>) {
        let s = self.physical_state();
        let h = self.config().target_height_m;
        for i in -3..=3 {
            let v = f64::from(i);
            pen.line(
                project([v, -GRID_M, 0.0]),
                project([v, GRID_M, 0.0]),
                1.0,
                color::FAINT,
            );
            pen.line(
                project([-GRID_M, v, 0.0]),
                project([GRID_M, v, 0.0]),
                1.0,
                color::FAINT,
            );
        }
        let center = [s[0], s[1], s[2] + h];
        pen.dot(project([center[0], center[1], 0.0]), 6.0, color::FAINT);
        pen.line(
            project([0.0, 0.0, 0.0]),
            project([0.0, 0.0, h]),
            1.0,
            color::GOAL,
        );
        pen.dot(project([0.0, 0.0, h]), 4.0, color::GOAL);
        let [bx, by, bz] = body_axes(s[6], s[7], s[8]);
        let arm = DRONE_SCALE * self.params().arm_m;
        let at = |axis: [f64; 3], d: f64| {
            project([
                center[0] + d * axis[0],
                center[1] + d * axis[1],
                center[2] + d * axis[2],
            ])
        };
        pen.line(at(bz, 0.0), at(bz, 0.6 * arm), 2.0, color::JOINT);
        pen.line(at(bx, -arm), at(bx, arm), 4.0, color::BODY);
        pen.line(at(by, -arm), at(by, arm), 4.0, color::BODY);
        for (axis, d, c) in [
            (by, arm, color::SECOND),
            (bx, -arm, color::SECOND),
            (by, -arm, color::SECOND),
            (bx, arm, color::ACCENT),
        ] {
            pen.dot(at(axis, d), 6.0, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_body_axes_are_orthonormal_and_identity_at_zero() {
        assert_eq!(
            body_axes(0.0, 0.0, 0.0),
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
        );
        let a = body_axes(0.3, -0.7, 2.0);
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = (0..3).map(|k| a[i][k] * a[j][k]).sum();
                assert!((dot - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        // Pitch up (θ > 0) tips the nose (body x) down, as ZYX angles do.
        assert!(body_axes(0.0, 0.5, 0.0)[0][2] < 0.0);
    }
}
