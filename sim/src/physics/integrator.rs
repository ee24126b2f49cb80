//! MuJoCo's RK4 step: four full `forward` evaluations (constraints included) per step.
//!
//! For slide and hinge joints MuJoCo's `mj_integratePos` is `q += h·v`, so its RK4 is the
//! classical one on `(q, v)` with tableau A = (½; 0 ½; 0 0 1), B = (⅙ ⅓ ⅓ ⅙); joint damping
//! enters `forward` as an explicit passive force (no implicit damping under RK4).

use super::data::Data;
use super::forward::forward;
use super::model::Model;

const RK4_A: [f64; 3] = [0.5, 0.5, 1.0];
const RK4_B: [f64; 4] = [1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0];

/// Advances the state by one timestep (`m.opt.timestep_s`) with `ctrl` held.
///
/// # Examples
/// ```
/// use llpm_sim::physics::{step, Data, Model};
/// let m = Model::walker2d();
/// let mut d = Data::new(&m);
/// d.ctrl.fill(0.5);
/// for _ in 0..4 {
///     step(&m, &mut d);
/// }
/// assert!((d.time - 0.008).abs() < 1e-15);
/// ```
pub fn step(m: &Model, d: &mut Data) {
    let nv = m.nv();
    let h = m.opt.timestep_s;
    let t0 = d.time;
    d.scratch.rk_qpos0.copy_from_slice(&d.qpos);
    d.scratch.rk_qvel0.copy_from_slice(&d.qvel);
    forward(m, d);
    d.scratch.rk_vel[..nv].copy_from_slice(&d.qvel);
    d.scratch.rk_acc[..nv].copy_from_slice(&d.qacc);
    for stage in 1..4 {
        let a = RK4_A[stage - 1];
        let s = &mut d.scratch;
        for j in 0..nv {
            let prev = (stage - 1) * nv + j;
            d.qpos[j] = s.rk_qpos0[j] + h * (a * s.rk_vel[prev]);
            d.qvel[j] = s.rk_qvel0[j] + h * (a * s.rk_acc[prev]);
        }
        d.time = t0 + a * h;
        forward(m, d);
        d.scratch.rk_vel[stage * nv..(stage + 1) * nv].copy_from_slice(&d.qvel);
        d.scratch.rk_acc[stage * nv..(stage + 1) * nv].copy_from_slice(&d.qacc);
    }
    let s = &mut d.scratch;
    for j in 0..nv {
        let mut dv = 0.0;
        let mut da = 0.0;
        for (k, b) in RK4_B.iter().enumerate() {
            dv += b * s.rk_vel[k * nv + j];
            da += b * s.rk_acc[k * nv + j];
        }
        d.qpos[j] = s.rk_qpos0[j] + h * dv;
        d.qvel[j] = s.rk_qvel0[j] + h * da;
    }
    d.time = t0 + h;
}

/// Runs `n` steps with `ctrl` held (Gymnasium's frame skip: `n = 4` per env step).
pub fn step_n(m: &Model, d: &mut Data, n: usize) {
    for _ in 0..n {
        step(m, d);
    }
}
