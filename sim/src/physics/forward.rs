//! [`forward`]: the stages of one dynamics evaluation, in order (see the module docs of
//! [`crate::physics`]).

use super::constraint;
use super::data::Data;
use super::forces::{passive_and_actuation, rne};
use super::kinematics::{crb, kinematics, velocities};
use super::model::Model;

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
    constraint::solve(m, &d.qpos, &d.qvel, s, &mut d.qacc);
}
