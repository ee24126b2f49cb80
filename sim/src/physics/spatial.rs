//! Planar spatial algebra: motion vectors `[ω_y, v_x, v_z]` and force vectors
//! `[n_y, f_x, f_z]`, expressed in world coordinates at the world origin, and rotations of
//! `[x, z]` points about +y.

/// Planar spatial motion `[ω_y, v_x, v_z]` (velocity of the point at the world origin) or
/// force `[n_y, f_x, f_z]` (moment about the world origin).
pub(crate) type Spatial = [f64; 3];

/// Rotates `[x, z]` by `angle` about +y.
#[inline]
pub(crate) fn rot(angle: f64, p: [f64; 2]) -> [f64; 2] {
    rot_sc(angle.sin_cos(), p)
}

/// [`rot`] with `(sin, cos)` of the angle given (the same bits as [`rot`]).
#[inline]
pub(crate) fn rot_sc((s, c): (f64, f64), p: [f64; 2]) -> [f64; 2] {
    [c * p[0] + s * p[1], -s * p[0] + c * p[1]]
}

/// `a ×m b` for planar motion vectors.
#[inline]
pub(crate) fn cross_motion(a: Spatial, b: Spatial) -> Spatial {
    [0.0, a[0] * b[2] - a[2] * b[0], -a[0] * b[1] + a[1] * b[0]]
}

/// `v ×f f` for a motion `v` and a force `f`.
#[inline]
pub(crate) fn cross_force(v: Spatial, f: Spatial) -> Spatial {
    [v[2] * f[1] - v[1] * f[2], v[0] * f[2], -v[0] * f[1]]
}

/// Inertia (row-major 3×3) times a motion vector.
#[inline]
pub(crate) fn mul_inert(i: &[f64; 9], v: Spatial) -> Spatial {
    [
        i[0] * v[0] + i[1] * v[1] + i[2] * v[2],
        i[3] * v[0] + i[4] * v[1] + i[5] * v[2],
        i[6] * v[0] + i[7] * v[1] + i[8] * v[2],
    ]
}

/// Motion · force (power).
#[inline]
pub(crate) fn dot(m: Spatial, f: Spatial) -> f64 {
    m[0] * f[0] + m[1] * f[1] + m[2] * f[2]
}

/// Velocity `[v_x, v_z]` of the world point `p` moving with spatial velocity `v`.
#[inline]
pub(crate) fn point_velocity(v: Spatial, p: [f64; 2]) -> [f64; 2] {
    [v[1] + v[0] * p[1], v[2] - v[0] * p[0]]
}
