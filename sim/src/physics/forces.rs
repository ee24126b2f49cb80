//! Smooth generalized forces: the bias force by recursive Newton–Euler, passive (damping,
//! spring) and actuator forces.

use super::data::DataScratch;
use super::model::Model;
use super::spatial::{cross_force, dot, mul_inert};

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
