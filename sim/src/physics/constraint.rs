//! Constraints as MuJoCo's soft constraints: joint limits and contacts (pyramidal friction
//! cones), with MuJoCo's impedance `d(r)` from `solimp`, regulariser
//! `R = (1 − d)/d · diagApprox` (diagApprox from `body_invweight0`/`dof_invweight0` at qpos0,
//! pyramid edges `R = 2μ²·R₀`) and reference acceleration `aref = −B·J·q̇ − K·d·(pos − margin)`
//! from `solref`. The regularised dual `min ½ fᵀ(A + R)f + fᵀ(J·a₀ − aref)`, `f ≥ 0`,
//! `A = J·M⁻¹·Jᵀ`, is strictly convex; projected Gauss–Seidel solves it to the tolerance in
//! `m.opt`, reaching the solution MuJoCo's Newton solver finds on the same rows. Every few
//! sweeps the active set the forces suggest is solved exactly and accepted when it satisfies
//! complementarity, so the result is the exact optimum, usually found at the first try
//! thanks to the warm start from the previous call's forces.
//!
//! Known differences from MuJoCo: parallel capsule–capsule pairs give one contact (MuJoCo
//! two); a capsule–capsule contact with friction (condim 3, unused by these models) takes the
//! in-plane tangent; `impratio` is 1, the cone pyramidal, `gap` 0, `solmix` equal.

use super::collision::{collide, contact_rows};
use super::data::{ConstraintScratch, Data, DataScratch};
use super::kinematics::{crb, kinematics};
use super::linalg::{chol_forward, chol_solve, cholesky};
use super::model::Model;
use super::spatial::point_velocity;

/// MuJoCo's `mjMINIMP` and `mjMAXIMP`.
const MIN_IMP: f64 = 0.0001;
const MAX_IMP: f64 = 0.9999;
/// MuJoCo's `mjMINVAL`.
const MIN_VAL: f64 = 1e-15;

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
fn add_point_jacobian(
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

/// MuJoCo's `body_invweight0` (translation, rotation) and `dof_invweight0` at qpos0.
pub(crate) fn invweights(m: &Model) -> (Vec<[f64; 2]>, Vec<f64>) {
    let nv = m.nv();
    let mut d = Data::new(m);
    let s = &mut d.scratch;
    kinematics(m, &d.qpos, s);
    crb(m, s);
    s.chol.copy_from_slice(&s.mass);
    cholesky(&mut s.chol, nv);
    let mut dof = vec![0.0; nv];
    let mut e = vec![0.0; nv];
    for (i, w) in dof.iter_mut().enumerate() {
        e.fill(0.0);
        e[i] = 1.0;
        chol_solve(&s.chol, nv, &mut e);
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
            chol_solve(&s.chol, nv, &mut e);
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

/// Builds the active rows (limits, then contacts), solves the dual by projected
/// Gauss–Seidel, and writes `qfrc_constraint = Jᵀ·f`.
pub(crate) fn solve(m: &Model, qpos: &[f64], qvel: &[f64], s: &mut DataScratch) {
    let nv = m.nv();
    let h = m.opt.timestep_s;
    let c = &mut s.con;
    c.nefc = 0;
    c.ncon = 0;
    s.qfrc_constraint.fill(0.0);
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
                let (k, bb) = ref_kb(&jnt.solref, &jnt.solimp, h);
                c.r[row] = ((1.0 - imp) * m.dof_invweight0[j] / imp).max(MIN_VAL);
                c.aref[row] = -bb * (-side * qvel[j]) - k * imp * (dist - jnt.margin);
                row += 1;
            }
        }
    }
    // Contacts.
    if m.opt.contacts {
        c.ncon = collide(m, &s.xpos, &s.xangle, &c.pairs, &mut c.contacts);
        for ci in 0..c.ncon {
            let con = c.contacts[ci];
            let (b1, b2) = (m.geoms[con.geom1].body, m.geoms[con.geom2].body);
            let imp = impedance(&con.solimp, con.dist, con.margin);
            let (k, bb) = ref_kb(&con.solref, &con.solimp, h);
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
                jr.fill(0.0);
                add_point_jacobian(m, &s.cdof, b2, con.pos, dir, 1.0, jr);
                add_point_jacobian(m, &s.cdof, b1, con.pos, dir, -1.0, jr);
                let vel: f64 = jr.iter().zip(qvel).map(|(a, b)| a * b).sum();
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
    c.nefc = row;
    let n = row;
    if n == 0 {
        c.iterations = 0;
        c.prev_n = 0;
        return;
    }
    // Y = L⁻¹Jᵀ, A + R = YᵀY + R, b = J·qacc_smooth − aref.
    for i in 0..n {
        let (jr, y) = (
            &c.jac[i * nv..(i + 1) * nv],
            &mut c.ljt[i * nv..(i + 1) * nv],
        );
        y.copy_from_slice(jr);
        chol_forward(&s.chol, nv, y);
        c.b[i] = jr
            .iter()
            .zip(&s.qacc_smooth)
            .map(|(a, b)| a * b)
            .sum::<f64>()
            - c.aref[i];
    }
    for i in 0..n {
        for j in 0..=i {
            let v: f64 = c.ljt[i * nv..(i + 1) * nv]
                .iter()
                .zip(&c.ljt[j * nv..(j + 1) * nv])
                .map(|(a, b)| a * b)
                .sum();
            c.ar[i * n + j] = v;
            c.ar[j * n + i] = v;
        }
        c.ar[i * n + i] += c.r[i];
    }
    // Projected Gauss–Seidel, warm-started from the previous solve's forces on the same rows
    // (the solution is unique, so the start only changes the number of sweeps).
    let mut p = 0;
    for i in 0..n {
        while p < c.prev_n && c.prev_keys[p] < c.keys[i] {
            p += 1;
        }
        c.force[i] = if p < c.prev_n && c.prev_keys[p] == c.keys[i] {
            c.prev_force[p]
        } else {
            0.0
        };
    }
    // Every few sweeps, guess the active set from the current forces and solve its linear
    // system exactly; accept when the guess satisfies complementarity (then f is the exact
    // optimum). PGS alone still converges if no guess is ever accepted.
    c.iterations = m.opt.solver_iterations;
    for it in 0..m.opt.solver_iterations {
        if it % 4 == 0 && exact_on_active_set(n, c) {
            c.iterations = it;
            break;
        }
        let mut change: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for i in 0..n {
            let arow = &c.ar[i * n..(i + 1) * n];
            let g: f64 = c.b[i]
                + arow
                    .iter()
                    .zip(&c.force[..n])
                    .map(|(a, f)| a * f)
                    .sum::<f64>();
            let old = c.force[i];
            let new = (old - g / arow[i]).max(0.0);
            c.force[i] = new;
            change = change.max((new - old).abs());
            scale = scale.max(new.abs());
        }
        if change <= m.opt.solver_tolerance * scale.max(1.0) {
            c.iterations = it + 1;
            break;
        }
    }
    c.prev_n = n;
    c.prev_keys[..n].copy_from_slice(&c.keys[..n]);
    c.prev_force[..n].copy_from_slice(&c.force[..n]);
    for i in 0..n {
        let f = c.force[i];
        for (q, jv) in s
            .qfrc_constraint
            .iter_mut()
            .zip(&c.jac[i * nv..(i + 1) * nv])
        {
            *q += jv * f;
        }
    }
}

/// Solves `(A+R)_SS·f_S = −b_S` on the rows with positive force; if `f_S ≥ 0` and every other
/// row's residual `b_i + (A+R)_iS·f_S ≥ 0`, writes `f` and returns true (the KKT point).
fn exact_on_active_set(n: usize, c: &mut ConstraintScratch) -> bool {
    let mut k = 0;
    for i in 0..n {
        if c.force[i] > 0.0 {
            c.active[k] = i;
            k += 1;
        }
    }
    for (a, &i) in c.active[..k].iter().enumerate() {
        for (bcol, &j) in c.active[..k].iter().enumerate() {
            c.sub[a * k + bcol] = c.ar[i * n + j];
        }
        c.rhs[a] = -c.b[i];
    }
    cholesky(&mut c.sub[..k * k], k);
    chol_solve(&c.sub[..k * k], k, &mut c.rhs[..k]);
    if c.rhs[..k].iter().any(|&f| f.is_nan() || f < 0.0) {
        return false;
    }
    let scale = c.rhs[..k].iter().fold(1.0_f64, |a, &f| a.max(f));
    let mut next = 0;
    for i in 0..n {
        if next < k && c.active[next] == i {
            next += 1;
            continue;
        }
        let g: f64 = c.b[i]
            + c.active[..k]
                .iter()
                .zip(&c.rhs[..k])
                .map(|(&j, f)| c.ar[i * n + j] * f)
                .sum::<f64>();
        if g < -1e-12 * scale {
            return false;
        }
    }
    c.force[..n].fill(0.0);
    for a in 0..k {
        c.force[c.active[a]] = c.rhs[a];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invweights_match_mujoco() {
        let m = Model::hopper();
        // MuJoCo 4.0.1 `body_invweight0`, `dof_invweight0` of hopper.xml.
        let body = [
            [0.084_922_396_388_975_24, 0.352_835_471_150_476_6],
            [0.051_923_310_146_107_036, 0.163_768_511_598_519_16],
            [0.049_595_118_644_259_75, 0.176_332_423_416_884_93],
            [0.066_902_710_768_218_69, 0.439_000_131_072_938_6],
        ];
        let dof = [
            0.190_927_915_470_601_3,
            0.063_839_273_696_324_38,
            1.058_506_413_451_429_7,
            0.917_357_304_007_976_3,
            0.842_309_231_715_840_8,
            0.900_038_143_919_495_5,
        ];
        for (b, w) in body.iter().enumerate() {
            for k in 0..2 {
                assert!(
                    (m.body_invweight0[b + 1][k] - w[k]).abs() < 1e-12,
                    "body {} {k}",
                    b + 1
                );
            }
        }
        for (i, w) in dof.iter().enumerate() {
            assert!((m.dof_invweight0[i] - w).abs() < 1e-12, "dof {i}");
        }
    }
}
