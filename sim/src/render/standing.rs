//! Hopper and Walker from the side: every capsule geom of the model at its world position
//! (body poses computed from the current `qpos` by the engine's own kinematics), the joints,
//! and the ground with a mark every half metre; the camera follows the torso along x in steps.

use super::color;
use super::renderer::{Draw, Pen};
use crate::physics::{kinematics, rot_sc, GeomShape};
use crate::standing::Standing;

/// Half-width of the view about the torso (m), and its bottom and top.
const HALF_WIDTH_M: f64 = 1.1;
const BOTTOM_M: f64 = -0.2;
const TOP_M: f64 = 2.0;
/// The camera follows the torso in steps of this much (m).
const CAMERA_STEP_M: f64 = 0.5;

impl Draw for Standing {
    /// About the torso's x, rounded to half a metre: the camera moves in steps, so that a
    /// figure swaying in place leaves the ground still (and a video's frames small).
    fn camera(&self) -> ([f64; 2], [f64; 2]) {
        let x = (self.data().qpos[0] / CAMERA_STEP_M).round() * CAMERA_STEP_M;
        ([x - HALF_WIDTH_M, BOTTOM_M], [x + HALF_WIDTH_M, TOP_M])
    }

    /// The left leg (Walker's bodies named `*_left`) behind, then the rest; the right leg in
    /// the accent colour, the torso in the body colour.
    fn draw(&self, pen: &mut Pen<'_>) {
        let model = self.model();
        let x = self.data().qpos[0];
        let first = (x / 0.5).floor() as i64 - 3;
        for i in first..first + 8 {
            let m = i as f64 * 0.5;
            pen.line([m, 0.0], [m - 0.08, -0.1], 1.0, color::FAINT);
        }
        pen.line(
            [x - 2.0 * HALF_WIDTH_M, 0.0],
            [x + 2.0 * HALF_WIDTH_M, 0.0],
            2.0,
            color::GROUND,
        );
        let qpos = &self.data().qpos;
        let data = pen.kinematics(model);
        kinematics(model, qpos, &mut data.scratch);
        // Drawing reads the poses back from the scratch data, then draws: two passes over
        // the geoms (left side first), no buffer.
        for pass in 0..2 {
            for geom in &model.geoms {
                let GeomShape::Capsule {
                    radius,
                    half_length,
                } = geom.shape
                else {
                    continue;
                };
                let name = &model.bodies[geom.body].name;
                let left = name.ends_with("_left");
                if left != (pass == 0) {
                    continue;
                }
                let data = pen.kinematics(model);
                let (pos, sc) = (
                    data.body_xpos(geom.body),
                    data.body_angle(geom.body).sin_cos(),
                );
                let off = rot_sc(sc, geom.pos);
                let ax = rot_sc(sc, geom.axis);
                let c = [pos[0] + off[0], pos[1] + off[1]];
                let a = [c[0] - ax[0] * half_length, c[1] - ax[1] * half_length];
                let b = [c[0] + ax[0] * half_length, c[1] + ax[1] * half_length];
                let fill = match (geom.body, left) {
                    (1, _) => color::BODY,
                    (_, true) => color::SECOND,
                    (_, false) => color::ACCENT,
                };
                pen.capsule(a, b, radius, fill);
            }
        }
        for joint in model.joints.iter().filter(|j| j.body > 1) {
            let data = pen.kinematics(model);
            let (pos, sc) = (
                data.body_xpos(joint.body),
                data.body_angle(joint.body).sin_cos(),
            );
            let off = rot_sc(sc, joint.pos);
            pen.dot([pos[0] + off[0], pos[1] + off[1]], 3.0, color::JOINT);
        }
    }
}
