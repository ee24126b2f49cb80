//! MuJoCo's `body_invweight0` and `dof_invweight0` at qpos0: the weights of the constraint
//! regulariser, which the MJCF reader stores in the [`Model`].

use super::super::data::Data;
use super::super::kinematics::{crb, kinematics};
use super::super::linalg::{chol_solve, cholesky, Dyn};
use super::super::model::Model;
use super::rows::add_point_jacobian;
use super::MIN_VAL;

/// MuJoCo's `body_invweight0` (translation, rotation) and `dof_invweight0` at qpos0.
pub(crate) fn invweights(m: &Model) -> (Vec<[f64; 2]>, Vec<f64>) {
    let nv = m.nv();
    let mut d = Data::new(m);
    let s = &mut d.scratch;
    kinematics(m, &d.qpos, s);
    crb(m, s);
    s.chol.copy_from_slice(&s.mass);
    cholesky(&mut s.chol, Dyn(nv));
    let mut dof = vec![0.0; nv];
    let mut e = vec![0.0; nv];
    for (i, w) in dof.iter_mut().enumerate() {
        e.fill(0.0);
        e[i] = 1.0;
        chol_solve(&s.chol, Dyn(nv), &mut e);
        *w = e[i];
    }
    let mut body = vec![[0.0; 2]; m.nbody()];
    let mut rows = [vec![0.0; nv], vec![0.0; nv], vec![0.0; nv]];
    for (b, w) in body.iter_mut().enumerate().skip(1) {
        let com = s.xcom[b];
        for r in rows.iter_mut() {
            r.fill(0.0);
        }
        add_point_jacobian(m, &s.cdof, b, com, [1.0, 0.0], 1.0, &mut rows[0]);
        add_point_jacobian(m, &s.cdof, b, com, [0.0, 1.0], 1.0, &mut rows[1]);
        let mut j = m.body_last_dof(b);
        while let Some(jj) = j {
            rows[2][jj] = s.cdof[jj][0];
            j = m.dof_parent[jj];
        }
        let mut quad = [0.0; 3];
        for (q, r) in quad.iter_mut().zip(&rows) {
            e.copy_from_slice(r);
            chol_solve(&s.chol, Dyn(nv), &mut e);
            *q = r.iter().zip(&e).map(|(a, b)| a * b).sum();
        }
        let (mut tran, mut rot) = ((quad[0] + quad[1]) / 3.0, quad[2] / 3.0);
        if tran < MIN_VAL && rot > MIN_VAL {
            tran = rot;
        } else if rot < MIN_VAL && tran > MIN_VAL {
            rot = tran;
        }
        *w = [tran, rot];
    }
    (body, dof)
}
