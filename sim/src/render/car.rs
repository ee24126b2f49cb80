//! The car from above: the target path and its track edges, the car's body at its pose, and
//! the path its rear axle drove (the trace), which ends at the car's current position.

use super::color;
use super::renderer::{Draw, Pen};
use crate::car::Car;

impl Draw for Car {
    /// The path's bounding box widened by the track's half-width and 5%.
    fn camera(&self) -> ([f64; 2], [f64; 2]) {
        let path = self.path();
        let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
        for i in 0..path.len() {
            let (x, y, _) = path.pose(i);
            lo = [lo[0].min(x), lo[1].min(y)];
            hi = [hi[0].max(x), hi[1].max(y)];
        }
        let pad =
            self.params().track_half_width_m + 0.05 * (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1e-6);
        ([lo[0] - pad, lo[1] - pad], [hi[0] + pad, hi[1] + pad])
    }

    /// The rear axle's position `(x, y)`.
    fn trace_point(&self) -> Option<[f64; 2]> {
        let [x, y, _, _] = self.pose();
        Some([x, y])
    }

    fn draw(&self, pen: &mut Pen<'_>) {
        let path = self.path();
        let half = self.params().track_half_width_m;
        // The track's edges, then the path, then its end.
        for side in [-1.0, 1.0] {
            let edge = (0..path.len()).map(|i| {
                let (x, y, yaw) = path.pose(i);
                [x - side * half * yaw.sin(), y + side * half * yaw.cos()]
            });
            pen.polyline(edge, 1.0, color::FAINT);
        }
        pen.polyline(
            (0..path.len()).map(|i| {
                let (x, y, _) = path.pose(i);
                [x, y]
            }),
            1.0,
            color::PATH,
        );
        if let Some(last) = path.len().checked_sub(1) {
            let (x, y, _) = path.pose(last);
            pen.dot([x, y], 5.0, color::GOAL);
        }
        // The body: a rectangle from behind the rear axle to ahead of the front one.
        let [x, y, yaw, _] = self.pose();
        let l = self.params().wheelbase_m;
        let (s, c) = yaw.sin_cos();
        let w = 0.3 * l;
        let corner =
            |along: f64, across: f64| [x + along * c - across * s, y + along * s + across * c];
        pen.polygon(
            &[
                corner(-0.25 * l, -w),
                corner(1.25 * l, -w),
                corner(1.25 * l, w),
                corner(-0.25 * l, w),
            ],
            color::ACCENT,
        );
        // The trace on top, ending in a dot at the rear axle.
        if let Some(end) = pen.trace().last().copied() {
            pen.trace_polyline(2.0, color::TRACE);
            pen.dot(end, 3.0, color::TRACE);
        }
    }
}
