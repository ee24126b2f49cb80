//! Acrobot as Gymnasium draws it: two links from a fixed pivot, and the goal height.

use super::color;
use super::renderer::{Draw, Pen};
use crate::acrobot::Acrobot;

/// Gymnasium's link lengths (m), as its renderer draws them.
const LINK_LENGTH_1: f64 = 1.0;
const LINK_LENGTH_2: f64 = 1.0;

impl Draw for Acrobot {
    fn camera(&self) -> ([f64; 2], [f64; 2]) {
        let r = 1.1 * (LINK_LENGTH_1 + LINK_LENGTH_2);
        ([-r, -r], [r, r])
    }

    /// The links at angles `θ1` (from hanging down) and `θ1 + θ2`; the goal line at the
    /// height the tip must pass (one link length above the pivot).
    fn draw(&self, pen: &mut Pen<'_>) {
        let [t1, t2, _, _] = self.physical_state();
        let r = 1.1 * (LINK_LENGTH_1 + LINK_LENGTH_2);
        pen.line([-r, LINK_LENGTH_1], [r, LINK_LENGTH_1], 1.0, color::GROUND);
        let p0 = [0.0, 0.0];
        let p1 = [LINK_LENGTH_1 * t1.sin(), -LINK_LENGTH_1 * t1.cos()];
        let p2 = [
            p1[0] + LINK_LENGTH_2 * (t1 + t2).sin(),
            p1[1] - LINK_LENGTH_2 * (t1 + t2).cos(),
        ];
        pen.capsule(p0, p1, 0.1, color::BODY);
        pen.capsule(p1, p2, 0.1, color::BODY);
        pen.dot(p0, 5.0, color::JOINT);
        pen.dot(p1, 5.0, color::JOINT);
        pen.dot(p2, 4.0, color::SECOND);
    }
}
