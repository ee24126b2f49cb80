//! Cubic splines through waypoints (as PythonRobotics' `cubic_spline_planner`) and the
//! densely sampled [`SampledPath`] the car env projects onto.

/// A natural cubic spline `y(x)` through knots with strictly increasing `x`.
#[derive(Debug, Clone)]
pub struct CubicSpline1D {
    x: Vec<f64>,
    a: Vec<f64>,
    b: Vec<f64>,
    c: Vec<f64>,
    d: Vec<f64>,
}

impl CubicSpline1D {
    /// Fits the spline (second derivative zero at both ends).
    ///
    /// # Panics
    /// If fewer than 2 knots are given, lengths differ, or `x` is not strictly increasing.
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        let n = x.len();
        assert!(
            n >= 2 && y.len() == n,
            "spline needs >= 2 knots of equal length"
        );
        let h: Vec<f64> = x.windows(2).map(|w| w[1] - w[0]).collect();
        assert!(h.iter().all(|&h| h > 0.0), "spline knots must increase");
        // Tridiagonal system for c (natural end conditions), Thomas algorithm.
        let mut lower = vec![0.0; n];
        let mut diag = vec![1.0; n];
        let mut upper = vec![0.0; n];
        let mut rhs = vec![0.0; n];
        for i in 1..n - 1 {
            lower[i] = h[i - 1];
            diag[i] = 2.0 * (h[i - 1] + h[i]);
            upper[i] = h[i];
            rhs[i] = 3.0 * (y[i + 1] - y[i]) / h[i] - 3.0 * (y[i] - y[i - 1]) / h[i - 1];
        }
        for i in 1..n {
            let m = lower[i] / diag[i - 1];
            diag[i] -= m * upper[i - 1];
            rhs[i] -= m * rhs[i - 1];
        }
        let mut c = vec![0.0; n];
        c[n - 1] = rhs[n - 1] / diag[n - 1];
        for i in (0..n - 1).rev() {
            c[i] = (rhs[i] - upper[i] * c[i + 1]) / diag[i];
        }
        let mut b = vec![0.0; n - 1];
        let mut d = vec![0.0; n - 1];
        for i in 0..n - 1 {
            d[i] = (c[i + 1] - c[i]) / (3.0 * h[i]);
            b[i] = (y[i + 1] - y[i]) / h[i] - h[i] * (c[i + 1] + 2.0 * c[i]) / 3.0;
        }
        Self {
            x: x.to_vec(),
            a: y.to_vec(),
            b,
            c,
            d,
        }
    }

    fn segment(&self, t: f64) -> (usize, f64) {
        let n = self.x.len();
        let i = match self.x.binary_search_by(|v| v.total_cmp(&t)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        }
        .min(n - 2);
        (i, t - self.x[i])
    }

    /// `(y, y', y'')` at `t` (extrapolates the end polynomials outside the knots).
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        let (i, dx) = self.segment(t);
        let (a, b, c, d) = (self.a[i], self.b[i], self.c[i], self.d[i]);
        (
            a + b * dx + c * dx * dx + d * dx * dx * dx,
            b + 2.0 * c * dx + 3.0 * d * dx * dx,
            2.0 * c + 6.0 * d * dx,
        )
    }
}

/// A planar curve `(x(s), y(s))`: two [`CubicSpline1D`]s over cumulative chord length `s`.
#[derive(Debug, Clone)]
pub struct CubicSpline2D {
    sx: CubicSpline1D,
    sy: CubicSpline1D,
    length: f64,
}

impl CubicSpline2D {
    /// Fits the curve through waypoints `(x[i], y[i])`.
    ///
    /// # Panics
    /// If fewer than 2 waypoints are given or two consecutive waypoints coincide.
    pub fn new(x: &[f64], y: &[f64]) -> Self {
        let mut s = vec![0.0];
        for i in 1..x.len() {
            s.push(s[i - 1] + (x[i] - x[i - 1]).hypot(y[i] - y[i - 1]));
        }
        let length = *s.last().unwrap();
        Self {
            sx: CubicSpline1D::new(&s, x),
            sy: CubicSpline1D::new(&s, y),
            length,
        }
    }

    /// Chord length of the waypoint polyline: the spline's parameter range `[0, length]`.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Position, heading (rad) and curvature (1/m) at parameter `s`.
    pub fn eval(&self, s: f64) -> (f64, f64, f64, f64) {
        let (x, dx, ddx) = self.sx.eval(s);
        let (y, dy, ddy) = self.sy.eval(s);
        let yaw = dy.atan2(dx);
        let k = (ddy * dx - ddx * dy) / (dx * dx + dy * dy).powf(1.5);
        (x, y, yaw, k)
    }
}

/// The projection of a point onto a [`SampledPath`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// Index of the path segment `[index, index + 1]` holding the foot point.
    pub index: usize,
    /// Arc length of the foot point along the path (m).
    pub s: f64,
    /// Signed lateral distance (m), positive when the point is left of the path.
    pub lateral: f64,
    /// Path heading at the foot point (rad).
    pub yaw: f64,
    /// Path curvature at the foot point (1/m, positive turning left).
    pub curvature: f64,
}

/// A path sampled every `ds` metres of arc length: the env's target path.
#[derive(Debug, Clone)]
pub struct SampledPath {
    x: Vec<f64>,
    y: Vec<f64>,
    yaw: Vec<f64>,
    curvature: Vec<f64>,
    s: Vec<f64>,
}

impl SampledPath {
    /// Samples `spline` every `ds` metres (the last sample at the spline's end).
    ///
    /// # Panics
    /// If `ds <= 0`.
    pub fn new(spline: &CubicSpline2D, ds: f64) -> Self {
        assert!(ds > 0.0);
        let n = (spline.length() / ds).ceil() as usize + 1;
        let mut p = Self {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            yaw: Vec::with_capacity(n),
            curvature: Vec::with_capacity(n),
            s: Vec::with_capacity(n),
        };
        let mut arc = 0.0;
        for i in 0..n {
            let t = (i as f64 * ds).min(spline.length());
            let (x, y, yaw, k) = spline.eval(t);
            if i > 0 {
                arc += (x - p.x[i - 1]).hypot(y - p.y[i - 1]);
            }
            p.x.push(x);
            p.y.push(y);
            p.yaw.push(yaw);
            p.curvature.push(k);
            p.s.push(arc);
        }
        p
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the path has no samples (never true for a built path).
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Arc length of the sampled path (m).
    pub fn length(&self) -> f64 {
        *self.s.last().unwrap()
    }

    /// Sample `i` as `(x, y, yaw)`.
    pub fn pose(&self, i: usize) -> (f64, f64, f64) {
        (self.x[i], self.y[i], self.yaw[i])
    }

    /// Projects `(px, py)` onto the path, searching the segments within `window` samples of
    /// `hint` (the previous projection's index), so that a path that crosses itself is followed
    /// in order. Allocation free.
    pub fn project(&self, px: f64, py: f64, hint: usize, window: usize) -> Projection {
        let last_seg = self.len() - 2;
        let lo = hint.saturating_sub(window).min(last_seg);
        let hi = (hint + window).min(last_seg);
        let mut best = (f64::INFINITY, lo, 0.0);
        for i in lo..=hi {
            let (ex, ey) = (self.x[i + 1] - self.x[i], self.y[i + 1] - self.y[i]);
            let len2 = ex * ex + ey * ey;
            let mut t = ((px - self.x[i]) * ex + (py - self.y[i]) * ey) / len2;
            // Points before the start / after the end project onto the extended end segments.
            if i != 0 {
                t = t.max(0.0);
            }
            if i != last_seg {
                t = t.min(1.0);
            }
            let (fx, fy) = (self.x[i] + t * ex, self.y[i] + t * ey);
            let dist2 = (px - fx).powi(2) + (py - fy).powi(2);
            if dist2 < best.0 {
                best = (dist2, i, t);
            }
        }
        let (_, i, t) = best;
        let (ex, ey) = (self.x[i + 1] - self.x[i], self.y[i + 1] - self.y[i]);
        let len = ex.hypot(ey);
        let lateral = (ex * (py - self.y[i]) - ey * (px - self.x[i])) / len;
        let dyaw = wrap_angle(self.yaw[i + 1] - self.yaw[i]);
        Projection {
            index: i,
            s: self.s[i] + t * (self.s[i + 1] - self.s[i]),
            lateral,
            yaw: wrap_angle(self.yaw[i] + t.clamp(0.0, 1.0) * dyaw),
            curvature: self.curvature[i]
                + t.clamp(0.0, 1.0) * (self.curvature[i + 1] - self.curvature[i]),
        }
    }
}

/// Wraps an angle into `[-π, π)`.
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    (a + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_interpolates_knots_and_is_natural() {
        let x = [0.0, 1.0, 2.5, 4.0];
        let y = [0.0, 2.0, -1.0, 0.5];
        let sp = CubicSpline1D::new(&x, &y);
        for (xi, yi) in x.iter().zip(y) {
            assert!((sp.eval(*xi).0 - yi).abs() < 1e-12);
        }
        assert!(sp.eval(0.0).2.abs() < 1e-12);
        assert!(sp.eval(4.0).2.abs() < 1e-9);
        // C1 continuity at an inner knot.
        let (l, r) = (sp.eval(1.0 - 1e-9).1, sp.eval(1.0 + 1e-9).1);
        assert!((l - r).abs() < 1e-6);
    }

    #[test]
    fn straight_path_projection_gives_signed_lateral_error() {
        let sp = CubicSpline2D::new(&[0.0, 5.0, 10.0], &[0.0, 0.0, 0.0]);
        let path = SampledPath::new(&sp, 0.1);
        let p = path.project(3.05, 0.4, 0, 200);
        assert!((p.lateral - 0.4).abs() < 1e-9);
        assert!((p.s - 3.05).abs() < 1e-9);
        assert!(p.yaw.abs() < 1e-9);
        assert!((path.project(3.0, -0.2, 30, 5).lateral + 0.2).abs() < 1e-9);
    }

    #[test]
    fn circle_curvature_is_inverse_radius() {
        let n = 17;
        let (x, y): (Vec<f64>, Vec<f64>) = (0..n)
            .map(|i| {
                let t = std::f64::consts::PI * i as f64 / (n - 1) as f64;
                (2.0 * t.sin(), 2.0 - 2.0 * t.cos())
            })
            .unzip();
        let sp = CubicSpline2D::new(&x, &y);
        let (_, _, _, k) = sp.eval(sp.length() / 2.0);
        assert!((k - 0.5).abs() < 0.01, "{k}");
    }
}
