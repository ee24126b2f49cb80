//! The constraint rows: joint limits within their margin, then contacts, each with its
//! Jacobian row, MuJoCo's impedance and regulariser `R` (and `D = 1/R`) and the reference
//! acceleration `aref` from `solref`.

use super::super::collision::{collide, contact_rows};
use super::super::data::DataScratch;
use super::super::linalg::Dim;
use super::super::model::Model;
use super::super::spatial::point_velocity;
use super::{MAX_IMP, MIN_IMP, MIN_VAL};

/// MuJoCo's `getimpedance`: impedance at violation `pos − margin`.
fn impedance(solimp: &[f64; 5], pos: f64, margin: f64) -> f64 {
    let dmin = solimp[0].clamp(MIN_IMP, MAX_IMP);
    let dmax = solimp[1].clamp(MIN_IMP, MAX_IMP);
    let width = solimp[2].max(0.0);
    let mid = solimp[3].clamp(MIN_IMP, MAX_IMP);
    let power = solimp[4].max(1.0);
    if dmin == dmax || width <= MIN_VAL {
        return 0.5 * (dmin + dmax);
    }
    let x = ((pos - margin) / width).abs();
    if x >= 1.0 || x <= 0.0 {
        return if x >= 1.0 { dmax } else { dmin };
    }
    // MuJoCo's `power`: exact shortcuts for the common powers 1 and 2.
    let pow = |a: f64, b: f64| {
        if b == 1.0 {
            a
        } else if b == 2.0 {
            a * a
        } else {
            a.powf(b)
        }
    };
    let y = if power == 1.0 {
        x
    } else if x <= mid {
        (1.0 / pow(mid, power - 1.0)) * pow(x, power)
    } else {
        1.0 - (1.0 / pow(1.0 - mid, power - 1.0)) * pow(1.0 - x, power)
    };
    dmin + y * (dmax - dmin)
}

/// Stiffness K and damping B of the reference acceleration (standard `solref` format only;
/// MuJoCo's direct format, negative values, is also handled).
fn ref_kb(solref: &[f64; 2], solimp: &[f64; 5], timestep: f64) -> (f64, f64) {
    let dmax = solimp[1].clamp(MIN_IMP, MAX_IMP);
    let mut r = *solref;
    if r[0] > 0.0 {
        r[0] = r[0].max(2.0 * timestep);
    }
    let k = if r[0] > 0.0 {
        1.0 / (dmax * dmax * r[0] * r[0] * r[1] * r[1]).max(MIN_VAL)
    } else {
        -r[0] / (dmax * dmax).max(MIN_VAL)
    };
    let b = if r[1] > 0.0 {
        2.0 / (dmax * r[0]).max(MIN_VAL)
    } else {
        -r[1] / dmax.max(MIN_VAL)
    };
    (k, b)
}

/// Adds `sign ·` (Jacobian of world point `p` on body `b`, projected on `dir`) to `row`.
pub(super) fn add_point_jacobian(
    m: &Model,
    s_cdof: &[[f64; 3]],
    b: usize,
    p: [f64; 2],
    dir: [f64; 2],
    sign: f64,
    row: &mut [f64],
) {
    let mut j = m.body_last_dof(b);
    while let Some(jj) = j {
        let v = point_velocity(s_cdof[jj], p);
        row[jj] += sign * (v[0] * dir[0] + v[1] * dir[1]);
        j = m.dof_parent[jj];
    }
}

/// Adds `sign ·` (Jacobian of world point `p` on body `b`) to `jx` (its x velocity) and `jz`.
fn add_point_jacobian_xz(
    m: &Model,
    s_cdof: &[[f64; 3]],
    b: usize,
    p: [f64; 2],
    sign: f64,
    jx: &mut [f64],
    jz: &mut [f64],
) {
    let mut j = m.body_last_dof(b);
    while let Some(jj) = j {
        let v = point_velocity(s_cdof[jj], p);
        jx[jj] += sign * v[0];
        jz[jj] += sign * v[1];
        j = m.dof_parent[jj];
    }
}

/// The active rows: joint limits within their margin, then contacts from `collision`, each
/// with its Jacobian row, regulariser `R`, its inverse `D` and reference acceleration.
pub(super) fn build_rows(m: &Model, qpos: &[f64], qvel: &[f64], s: &mut DataScratch, nv: impl Dim) {
    let nv = nv.get();
    let h = m.opt.timestep_s;
    let c = &mut s.con;
    c.nefc = 0;
    c.ncon = 0;
    if c.kb_timestep != h {
        // `solref`'s stiffness and damping per limit and per contact pair, once per timestep.
        for (kb, jnt) in c.limit_kb.iter_mut().zip(&m.joints) {
            *kb = ref_kb(&jnt.solref, &jnt.solimp, h);
        }
        for (kb, pair) in c.pair_kb.iter_mut().zip(&c.pairs) {
            *kb = ref_kb(&pair.solref, &pair.solimp, h);
        }
        c.kb_timestep = h;
    }
    let mut row = 0;
    // Joint limits: dist = q − lo (lower), hi − q (upper); Jacobian ∓1.
    if m.opt.joint_limits {
        for (j, jnt) in m.joints.iter().enumerate() {
            if !jnt.limited {
                continue;
            }
            for (side, limit) in [(-1.0, jnt.range[0]), (1.0, jnt.range[1])] {
                let dist = side * (limit - qpos[j]);
                if dist >= jnt.margin {
                    continue;
                }
                let jr = &mut c.jac[row * nv..(row + 1) * nv];
                jr.fill(0.0);
                jr[j] = -side;
                c.keys[row] = 2 * j + usize::from(side > 0.0);
                let imp = impedance(&jnt.solimp, dist, jnt.margin);
                let (k, bb) = c.limit_kb[j];
                c.r[row] = ((1.0 - imp) * m.dof_invweight0[j] / imp).max(MIN_VAL);
                c.aref[row] = -bb * (-side * qvel[j]) - k * imp * (dist - jnt.margin);
                row += 1;
            }
        }
    }
    // Contacts.
    if m.opt.contacts {
        c.ncon = collide(m, &s.xpos, &s.xsincos, &c.pairs, &mut c.contacts);
        for ci in 0..c.ncon {
            let con = c.contacts[ci];
            let (b1, b2) = (m.geoms[con.geom1].body, m.geoms[con.geom2].body);
            let imp = impedance(&con.solimp, con.dist, con.margin);
            let (k, bb) = c.pair_kb[con.key / 2];
            let tran = m.body_invweight0[b1][0] + m.body_invweight0[b2][0];
            let n_rows = contact_rows(con.dim);
            let r = if con.dim == 1 {
                (1.0 - imp) * tran / imp
            } else {
                let r0 = ((1.0 - imp) * (tran + con.mu * con.mu * tran) / imp).max(MIN_VAL);
                2.0 * con.mu * con.mu * r0
            };
            // Rows: pyramid edges normal ± μ·tangent (in-plane tangent), then the two edges
            // normal ± μ·(out-of-plane tangent) merged into one: their Jacobians are both the
            // normal's (the tangent's is zero), so they share the optimum f/2 each, which is
            // exactly one row with force f and regulariser R/2.
            // The contact point's Jacobian (x and z rows; b2's point minus b1's) and velocity,
            // once per contact: each row's is their projection on its direction.
            c.jpx.fill(0.0);
            c.jpz.fill(0.0);
            add_point_jacobian_xz(m, &s.cdof, b2, con.pos, 1.0, &mut c.jpx, &mut c.jpz);
            add_point_jacobian_xz(m, &s.cdof, b1, con.pos, -1.0, &mut c.jpx, &mut c.jpz);
            let vx: f64 = c.jpx.iter().zip(qvel).map(|(a, b)| a * b).sum();
            let vz: f64 = c.jpz.iter().zip(qvel).map(|(a, b)| a * b).sum();
            let first = row;
            for e in 0..n_rows {
                let (tw, mu_sign) = match e {
                    0 if con.dim == 1 => (0.0, 0.0),
                    0 => (1.0, 1.0),
                    1 => (1.0, -1.0),
                    _ => (0.0, 0.0),
                };
                let dir = [
                    con.normal[0] + tw * mu_sign * con.mu * con.tangent[0],
                    con.normal[1] + tw * mu_sign * con.mu * con.tangent[1],
                ];
                c.keys[row] = 2 * nv + 4 * con.key + e;
                let jr = &mut c.jac[row * nv..(row + 1) * nv];
                for ((j, x), z) in jr.iter_mut().zip(&c.jpx).zip(&c.jpz) {
                    *j = dir[0] * x + dir[1] * z;
                }
                let vel = dir[0] * vx + dir[1] * vz;
                c.r[row] = if e == 2 {
                    0.5 * r.max(MIN_VAL)
                } else {
                    r.max(MIN_VAL)
                };
                c.aref[row] = -bb * vel - k * imp * (con.dist - con.margin);
                row += 1;
            }
            debug_assert_eq!(row - first, n_rows);
        }
    }
    for i in 0..row {
        c.d[i] = 1.0 / c.r[i];
    }
    c.nefc = row;
}
