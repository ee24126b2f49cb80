//! Kinematics: body poses, centres of mass, dof motion subspaces and spatial inertias from
//! `qpos`, body velocities from `qvel`, and the mass matrix by the composite-rigid-body
//! algorithm.

use super::data::DataScratch;
use super::model::{JointKind, Model};
use super::spatial::{cross_motion, dot, mul_inert, rot_sc};

/// Body poses, centres of mass, dof motion subspaces and spatial inertias from `qpos`.
pub(crate) fn kinematics(m: &Model, qpos: &[f64], s: &mut DataScratch) {
    s.xpos[0] = [0.0; 2];
    s.xangle[0] = 0.0;
    s.xsincos[0] = (0.0, 1.0);
    s.xcom[0] = [0.0; 2];
    s.cinert[0] = [0.0; 9];
    for (b, body) in m.bodies.iter().enumerate().skip(1) {
        let p = body.parent;
        // `sin_cos` once per distinct angle: the parent's, then after each hinge.
        let off = rot_sc(s.xsincos[p], body.pos);
        let mut pos = [s.xpos[p][0] + off[0], s.xpos[p][1] + off[1]];
        let mut ang = s.xangle[p] + body.angle;
        let mut sc = if ang == s.xangle[p] {
            s.xsincos[p]
        } else {
            ang.sin_cos()
        };
        for j in body.joint_start..body.joint_start + body.joint_count {
            let jnt = &m.joints[j];
            let a = rot_sc(sc, jnt.pos);
            let anchor = [pos[0] + a[0], pos[1] + a[1]];
            let dq = qpos[j] - jnt.qpos0;
            match jnt.kind {
                JointKind::Slide => {
                    let ax = rot_sc(sc, jnt.axis);
                    s.cdof[j] = [0.0, ax[0], ax[1]];
                    pos = [pos[0] + ax[0] * dq, pos[1] + ax[1] * dq];
                }
                JointKind::Hinge => {
                    let sg = jnt.hinge_sign;
                    s.cdof[j] = [sg, -sg * anchor[1], sg * anchor[0]];
                    ang += sg * dq;
                    sc = ang.sin_cos();
                    let a = rot_sc(sc, jnt.pos);
                    pos = [anchor[0] - a[0], anchor[1] - a[1]];
                }
            }
        }
        s.xpos[b] = pos;
        s.xangle[b] = ang;
        s.xsincos[b] = sc;
        let c = rot_sc(sc, body.com);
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
