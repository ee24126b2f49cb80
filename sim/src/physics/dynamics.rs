//! Smooth dynamics: kinematics, composite-rigid-body mass matrix, recursive Newton–Euler
//! bias forces, passive and actuator forces, and `forward` (which adds the constraints).
//!
//! Spatial vectors are planar and expressed in world coordinates at the world origin:
//! motion `[ω_y, v_x, v_z]`, force `[n_y, f_x, f_z]` (see [`Spatial`]).

use super::constraint;
use super::data::{Data, DataScratch, Spatial};
use super::model::{JointKind, Model};

/// Rotates `[x, z]` by `angle` about +y.
#[inline]
pub(crate) fn rot(angle: f64, p: [f64; 2]) -> [f64; 2] {
    let (s, c) = angle.sin_cos();
    [c * p[0] + s * p[1], -s * p[0] + c * p[1]]
}

/// `a ×m b` for planar motion vectors.
#[inline]
fn cross_motion(a: Spatial, b: Spatial) -> Spatial {
    [0.0, a[0] * b[2] - a[2] * b[0], -a[0] * b[1] + a[1] * b[0]]
}

/// `v ×f f` for a motion `v` and a force `f`.
#[inline]
fn cross_force(v: Spatial, f: Spatial) -> Spatial {
    [v[2] * f[1] - v[1] * f[2], v[0] * f[2], -v[0] * f[1]]
}

/// Inertia (row-major 3×3) times a motion vector.
#[inline]
fn mul_inert(i: &[f64; 9], v: Spatial) -> Spatial {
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

/// Body poses, centres of mass, dof motion subspaces and spatial inertias from `qpos`.
pub(crate) fn kinematics(m: &Model, qpos: &[f64], s: &mut DataScratch) {
    s.xpos[0] = [0.0; 2];
    s.xangle[0] = 0.0;
    s.xcom[0] = [0.0; 2];
    s.cinert[0] = [0.0; 9];
    for (b, body) in m.bodies.iter().enumerate().skip(1) {
        let p = body.parent;
        let off = rot(s.xangle[p], body.pos);
        let mut pos = [s.xpos[p][0] + off[0], s.xpos[p][1] + off[1]];
        let mut ang = s.xangle[p] + body.angle;
        for j in body.joint_start..body.joint_start + body.joint_count {
            let jnt = &m.joints[j];
            let a = rot(ang, jnt.pos);
            let anchor = [pos[0] + a[0], pos[1] + a[1]];
            let dq = qpos[j] - jnt.qpos0;
            match jnt.kind {
                JointKind::Slide => {
                    let ax = rot(ang, jnt.axis);
                    s.cdof[j] = [0.0, ax[0], ax[1]];
                    pos = [pos[0] + ax[0] * dq, pos[1] + ax[1] * dq];
                }
                JointKind::Hinge => {
                    let sg = jnt.hinge_sign;
                    s.cdof[j] = [sg, -sg * anchor[1], sg * anchor[0]];
                    ang += sg * dq;
                    let a = rot(ang, jnt.pos);
                    pos = [anchor[0] - a[0], anchor[1] - a[1]];
                }
            }
        }
        s.xpos[b] = pos;
        s.xangle[b] = ang;
        let c = rot(ang, body.com);
        let c = [pos[0] + c[0], pos[1] + c[1]];
        s.xcom[b] = c;
        let mass = body.mass;
        s.cinert[b] = [
            body.inertia_yy + mass * (c[0] * c[0] + c[1] * c[1]),
            mass * c[1],
            -mass * c[0],
            mass * c[1],
            mass,
            0.0,
            -mass * c[0],
            0.0,
            mass,
        ];
    }
}

/// Body velocities and dof subspace derivatives from `qvel` (after [`kinematics`]).
pub(crate) fn velocities(m: &Model, qvel: &[f64], s: &mut DataScratch) {
    s.cvel[0] = [0.0; 3];
    for (b, body) in m.bodies.iter().enumerate().skip(1) {
        let mut v = s.cvel[body.parent];
        for j in body.joint_start..body.joint_start + body.joint_count {
            s.cdof_dot[j] = cross_motion(v, s.cdof[j]);
            for k in 0..3 {
                v[k] += s.cdof[j][k] * qvel[j];
            }
        }
        s.cvel[b] = v;
    }
}

/// Mass matrix by the composite-rigid-body algorithm, armature on the diagonal.
pub(crate) fn crb(m: &Model, s: &mut DataScratch) {
    let nv = m.nv();
    s.crb.copy_from_slice(&s.cinert);
    for b in (1..m.nbody()).rev() {
        let p = m.bodies[b].parent;
        if p != 0 {
            let child = s.crb[b];
            for (x, c) in s.crb[p].iter_mut().zip(child) {
                *x += c;
            }
        }
    }
    s.mass.fill(0.0);
    for i in 0..nv {
        let f = mul_inert(&s.crb[m.joints[i].body], s.cdof[i]);
        let mut j = Some(i);
        while let Some(jj) = j {
            let v = dot(s.cdof[jj], f);
            s.mass[i * nv + jj] = v;
            s.mass[jj * nv + i] = v;
            j = m.dof_parent[jj];
        }
        s.mass[i * nv + i] += m.joints[i].armature;
    }
}

/// Bias force C(q, q̇)·q̇ + g(q) by recursive Newton–Euler with zero joint acceleration.
pub(crate) fn rne(m: &Model, qvel: &[f64], s: &mut DataScratch) {
    let g = m.opt.gravity;
    s.cacc[0] = [0.0, -g[0], -g[1]];
    for (b, body) in m.bodies.iter().enumerate().skip(1) {
        let mut a = s.cacc[body.parent];
        for j in body.joint_start..body.joint_start + body.joint_count {
            for k in 0..3 {
                a[k] += s.cdof_dot[j][k] * qvel[j];
            }
        }
        s.cacc[b] = a;
        let iv = mul_inert(&s.cinert[b], s.cvel[b]);
        let ia = mul_inert(&s.cinert[b], a);
        let vf = cross_force(s.cvel[b], iv);
        s.cfrc[b] = [ia[0] + vf[0], ia[1] + vf[1], ia[2] + vf[2]];
    }
    for b in (1..m.nbody()).rev() {
        let p = m.bodies[b].parent;
        if p != 0 {
            let f = s.cfrc[b];
            for k in 0..3 {
                s.cfrc[p][k] += f[k];
            }
        }
    }
    for (j, jnt) in m.joints.iter().enumerate() {
        s.qfrc_bias[j] = dot(s.cdof[j], s.cfrc[jnt.body]);
    }
}

/// Passive (damping, spring) and actuator forces.
pub(crate) fn passive_and_actuation(
    m: &Model,
    d_qpos: &[f64],
    d_qvel: &[f64],
    ctrl: &[f64],
    s: &mut DataScratch,
) {
    for (j, jnt) in m.joints.iter().enumerate() {
        s.qfrc_passive[j] = -jnt.damping * d_qvel[j] - jnt.stiffness * (d_qpos[j] - jnt.springref);
    }
    s.qfrc_actuator.fill(0.0);
    for (a, act) in m.actuators.iter().enumerate() {
        let u = if act.ctrllimited {
            ctrl[a].clamp(act.ctrlrange[0], act.ctrlrange[1])
        } else {
            ctrl[a]
        };
        s.qfrc_actuator[act.joint] += act.gear * u;
    }
}

/// In-place Cholesky factorisation of the row-major `n×n` SPD matrix in `l` (lower part).
pub(crate) fn cholesky(l: &mut [f64], n: usize) {
    for j in 0..n {
        let mut d = l[j * n + j];
        for k in 0..j {
            d -= l[j * n + k] * l[j * n + k];
        }
        let d = d.sqrt();
        l[j * n + j] = d;
        for i in j + 1..n {
            let mut v = l[i * n + j];
            for k in 0..j {
                v -= l[i * n + k] * l[j * n + k];
            }
            l[i * n + j] = v / d;
        }
    }
}

/// Solves `L·y = x` in place (forward substitution) with the factor from [`cholesky`].
pub(crate) fn chol_forward(l: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

/// Solves `L·Lᵀ·x = x` in place with the factor from [`cholesky`].
pub(crate) fn chol_solve(l: &[f64], n: usize, x: &mut [f64]) {
    for i in 0..n {
        let mut v = x[i];
        for k in 0..i {
            v -= l[i * n + k] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
    for i in (0..n).rev() {
        let mut v = x[i];
        for k in i + 1..n {
            v -= l[k * n + i] * x[k];
        }
        x[i] = v / l[i * n + i];
    }
}

/// Computes `qacc` (and every intermediate quantity) from `qpos`, `qvel`, `ctrl`:
/// smooth dynamics, then joint limits and contacts when enabled in `m.opt`.
///
/// # Examples
/// ```
/// use llpm_sim::physics::{forward, Data, Model};
/// let m = Model::hopper();
/// let mut d = Data::new(&m);
/// forward(&m, &mut d);
/// assert!(d.qacc.iter().all(|a| a.is_finite()));
/// ```
pub fn forward(m: &Model, d: &mut Data) {
    let nv = m.nv();
    let s = &mut d.scratch;
    kinematics(m, &d.qpos, s);
    velocities(m, &d.qvel, s);
    crb(m, s);
    rne(m, &d.qvel, s);
    passive_and_actuation(m, &d.qpos, &d.qvel, &d.ctrl, s);
    for j in 0..nv {
        s.qfrc_smooth[j] = s.qfrc_passive[j] + s.qfrc_actuator[j] - s.qfrc_bias[j];
    }
    s.chol.copy_from_slice(&s.mass);
    cholesky(&mut s.chol, nv);
    s.qacc_smooth.copy_from_slice(&s.qfrc_smooth);
    chol_solve(&s.chol, nv, &mut s.qacc_smooth);
    constraint::solve(m, &d.qpos, &d.qvel, s);
    d.qacc.copy_from_slice(&s.qacc_smooth);
    for j in 0..nv {
        s.tmp[j] = s.qfrc_constraint[j];
    }
    if s.con.nefc > 0 {
        chol_solve(&s.chol, nv, &mut s.tmp);
        for j in 0..nv {
            d.qacc[j] += s.tmp[j];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_small_spd_system() {
        let mut l = vec![4.0, 2.0, 2.0, 3.0];
        let a = l.clone();
        cholesky(&mut l, 2);
        let mut x = vec![1.0, 2.0];
        chol_solve(&l, 2, &mut x);
        let r0 = a[0] * x[0] + a[1] * x[1] - 1.0;
        let r1 = a[2] * x[0] + a[3] * x[1] - 2.0;
        assert!(r0.abs() < 1e-14 && r1.abs() < 1e-14);
    }
}
