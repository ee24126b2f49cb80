//! Constraints as MuJoCo's soft constraints: joint limits and contacts (pyramidal friction
//! cones), with MuJoCo's impedance `d(r)` from `solimp`, regulariser
//! `R = (1 − d)/d · diagApprox` (diagApprox from `body_invweight0`/`dof_invweight0` at qpos0,
//! pyramid edges `R = 2μ²·R₀`) and reference acceleration `aref = −B·J·q̇ − K·d·(pos − margin)`
//! from `solref`. MuJoCo's primal problem on these rows,
//! `min_a ½(a − a₀)ᵀM(a − a₀) + Σᵢ ½Dᵢ·min(Jᵢa − arefᵢ, 0)²` with `D = 1/R` (the dual of the
//! regularised `min ½ fᵀ(J·M⁻¹·Jᵀ + R)f + fᵀ(J·a₀ − aref)`, `f ≥ 0`), is strictly convex and
//! piecewise quadratic; Newton's method with an exact line search, as MuJoCo's Newton solver,
//! reaches its exact optimum in finitely many steps, each one Cholesky factorisation of the
//! `nv × nv` Hessian `M + Σ_active Dᵢ·JᵢᵀJᵢ` (6×6 for Hopper, 9×9 for Walker2d, whatever the
//! row count). Warm-started from the previous call's active set, one factorisation usually
//! suffices.
//!
//! Known differences from MuJoCo: parallel capsule–capsule pairs give one contact (MuJoCo
//! two); a capsule–capsule contact with friction (condim 3, unused by these models) takes the
//! in-plane tangent; `impratio` is 1, the cone pyramidal, `gap` 0, `solmix` equal.

use super::collision::{collide, contact_rows};
use super::data::{ConstraintScratch, Data, DataScratch};
use super::kinematics::{crb, kinematics};
use super::linalg::{chol_solve, cholesky, with_dim, Dim, Dyn};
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

/// Builds the constraint rows (limits, then contacts), solves the constrained dynamics for
/// `qacc` (see [`solve_primal`]) and writes `qfrc_constraint`; without rows, `qacc` is
/// `M⁻¹·qfrc_smooth` by a Cholesky factorisation of `M`.
pub(crate) fn solve(m: &Model, qpos: &[f64], qvel: &[f64], s: &mut DataScratch, qacc: &mut [f64]) {
    with_dim!(m.nv(), |nv| solve_dim(m, qpos, qvel, s, qacc, nv));
}

/// [`solve`] with the dof count as a [`Dim`].
fn solve_dim(
    m: &Model,
    qpos: &[f64],
    qvel: &[f64],
    s: &mut DataScratch,
    qacc: &mut [f64],
    nv: impl Dim,
) {
    build_rows(m, qpos, qvel, s, nv);
    if s.con.nefc == 0 {
        s.con.iterations = 0;
        s.con.prev_n = 0;
        s.qfrc_constraint.fill(0.0);
        s.chol.copy_from_slice(&s.mass);
        cholesky(&mut s.chol, nv);
        qacc.copy_from_slice(&s.qfrc_smooth);
        chol_solve(&s.chol, nv, qacc);
        return;
    }
    solve_primal(m, s, qacc, nv);
}

/// The active rows: joint limits within their margin, then contacts from `collision`, each
/// with its Jacobian row, regulariser `R`, its inverse `D` and reference acceleration.
fn build_rows(m: &Model, qpos: &[f64], qvel: &[f64], s: &mut DataScratch, nv: impl Dim) {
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

/// MuJoCo's primal problem on the rows built by [`build_rows`]:
/// `min_a ½(a − a₀)ᵀM(a − a₀) + Σᵢ ½Dᵢ·min(Jᵢa − arefᵢ, 0)²`, `a₀ = M⁻¹·qfrc_smooth`,
/// `D = 1/R` (the dual of the regularised `min ½fᵀ(A+R)f + fᵀ(J·a₀ − aref)`, `f ≥ 0`; the
/// row forces are `fᵢ = −Dᵢ·min(Jᵢa − arefᵢ, 0)`), solved by Newton's method with an exact
/// line search as MuJoCo's Newton solver, to the exact optimum: on the active set `S` (rows
/// with `Jᵢa < arefᵢ`) the cost is quadratic with Hessian `H = M + Σ_S Dᵢ·JᵢᵀJᵢ` (`nv × nv`,
/// factorised by Cholesky), so each Newton step lands on the minimiser of one region's
/// quadratic, accepted when that minimiser's own active set is `S` (complementarity within
/// `m.opt.solver_tolerance`). The first guess of `S` is the rows active in the previous call
/// (by key), so one factorisation usually suffices; without a warm start it is `S = ∅`.
fn solve_primal(m: &Model, s: &mut DataScratch, qacc: &mut [f64], dim: impl Dim) {
    let nv = dim.get();
    let c = &mut s.con;
    let n = c.nefc;
    // First guess of the active set: the rows active in the previous solve (keys increase).
    let mut p = 0;
    for i in 0..n {
        while p < c.prev_n && c.prev_keys[p] < c.keys[i] {
            p += 1;
        }
        c.active[i] = p < c.prev_n && c.prev_keys[p] == c.keys[i];
    }
    let tol = m.opt.solver_tolerance;
    region_minimiser(dim, &s.mass, &s.qfrc_smooth, c, &mut s.chol, qacc);
    residuals(dim, n, c, qacc, Buf::Jar);
    let mut factorisations = 1;
    let mut converged = consistent(n, c, &c.jar, tol);
    while !converged && factorisations < m.opt.solver_iterations.max(1) {
        // Newton: S = the active set at the current point a; a' = its quadratic's minimiser.
        for i in 0..n {
            c.active[i] = c.jar[i] < 0.0;
        }
        let a_new = &mut s.qacc_newton;
        region_minimiser(dim, &s.mass, &s.qfrc_smooth, c, &mut s.chol, a_new);
        factorisations += 1;
        residuals(dim, n, c, a_new, Buf::JarNew);
        if consistent(n, c, &c.jar_new, tol) {
            qacc.copy_from_slice(a_new);
            c.jar[..n].copy_from_slice(&c.jar_new[..n]);
            converged = true;
            break;
        }
        // Exact line search from a towards a'.
        for k in 0..nv {
            c.dir[k] = a_new[k] - qacc[k];
        }
        for i in 0..n {
            c.jdir[i] = c.jar_new[i] - c.jar[i];
        }
        let t = line_search(dim, n, &s.mass, &s.qfrc_smooth, qacc, c);
        for k in 0..nv {
            qacc[k] += t * c.dir[k];
        }
        residuals(dim, n, c, qacc, Buf::Jar);
    }
    c.iterations = factorisations;
    if !converged {
        // Out of iterations after a line search: the forces of the point reached.
        for i in 0..n {
            c.active[i] = c.jar[i] < 0.0;
        }
    }
    // Forces fᵢ = −Dᵢ·(Jᵢa − arefᵢ) on the active set, qfrc_constraint = Jᵀf.
    s.qfrc_constraint.fill(0.0);
    c.prev_n = 0;
    for i in 0..n {
        c.force[i] = if c.active[i] { -c.d[i] * c.jar[i] } else { 0.0 };
        if c.active[i] {
            c.prev_keys[c.prev_n] = c.keys[i];
            c.prev_n += 1;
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
}

/// Which residual buffer [`residuals`] writes.
#[derive(Clone, Copy)]
enum Buf {
    Jar,
    JarNew,
}

/// The minimiser of the cost's quadratic on the active set `c.active`: solves
/// `(M + Σ_S Dᵢ·JᵢᵀJᵢ)·a = qfrc_smooth + Σ_S Dᵢ·arefᵢ·Jᵢᵀ` into `a` (`chol` holds the factor).
fn region_minimiser(
    dim: impl Dim,
    mass: &[f64],
    qfrc_smooth: &[f64],
    c: &ConstraintScratch,
    chol: &mut [f64],
    a: &mut [f64],
) {
    let nv = dim.get();
    chol.copy_from_slice(mass);
    a.copy_from_slice(qfrc_smooth);
    for i in 0..c.nefc {
        if !c.active[i] {
            continue;
        }
        let jr = &c.jac[i * nv..(i + 1) * nv];
        let di = c.d[i];
        let da = di * c.aref[i];
        for (k, (&jk, ak)) in jr.iter().zip(a.iter_mut()).enumerate() {
            if jk == 0.0 {
                continue;
            }
            *ak += da * jk;
            let djk = di * jk;
            // Lower triangle only: `cholesky` reads nothing else.
            let hrow = &mut chol[k * nv..k * nv + k + 1];
            for (h, &jl) in hrow.iter_mut().zip(jr) {
                *h += djk * jl;
            }
        }
    }
    cholesky(chol, dim);
    chol_solve(chol, dim, a);
}

/// `J·a − aref` into `c.jar` or `c.jar_new`.
fn residuals(nv: impl Dim, n: usize, c: &mut ConstraintScratch, a: &[f64], out: Buf) {
    let nv = nv.get();
    let a = &a[..nv];
    for i in 0..n {
        let jr = &c.jac[i * nv..(i + 1) * nv];
        let v = jr.iter().zip(a).map(|(j, x)| j * x).sum::<f64>() - c.aref[i];
        match out {
            Buf::Jar => c.jar[i] = v,
            Buf::JarNew => c.jar_new[i] = v,
        }
    }
}

/// Whether the point with residuals `jar` lies in the region of `c.active`: active rows
/// push (`Jᵢa ≤ arefᵢ`) and inactive ones would not (`Jᵢa ≥ arefᵢ`), each up to a force of
/// `tol · max(1, largest force)`.
fn consistent(n: usize, c: &ConstraintScratch, jar: &[f64], tol: f64) -> bool {
    let mut scale: f64 = 1.0;
    for i in 0..n {
        if c.active[i] {
            scale = scale.max(-c.d[i] * jar[i]);
        }
    }
    let bound = tol * scale;
    (0..n).all(|i| {
        let f = -c.d[i] * jar[i];
        if c.active[i] {
            f >= -bound
        } else {
            f <= bound
        }
    })
}

/// Exact minimiser `t ≥ 0` of the (convex, piecewise quadratic) cost along `a + t·dir`,
/// with `c.jar` the residuals at `a` and `c.jdir = J·dir`: the derivative
/// `dirᵀ(M·a − qfrc_smooth) + t·dirᵀM·dir + Σᵢ Dᵢ·jdirᵢ·min(jarᵢ + t·jdirᵢ, 0)` is piecewise
/// linear and increasing; walk its pieces from `t = 0` to the one holding its root.
fn line_search(
    nv: impl Dim,
    n: usize,
    mass: &[f64],
    qfrc_smooth: &[f64],
    a: &[f64],
    c: &ConstraintScratch,
) -> f64 {
    let nv = nv.get();
    let (mut alpha, mut beta) = (0.0, 0.0);
    for k in 0..nv {
        let row = &mass[k * nv..(k + 1) * nv];
        let ma: f64 = row.iter().zip(a).map(|(x, y)| x * y).sum();
        let md: f64 = row.iter().zip(&c.dir[..nv]).map(|(x, y)| x * y).sum();
        alpha += c.dir[k] * (ma - qfrc_smooth[k]);
        beta += c.dir[k] * md;
    }
    let mut t = 0.0;
    // Each pass crosses at least one breakpoint; n + 1 passes reach the last piece.
    for _ in 0..=n {
        let mut next = f64::INFINITY;
        for i in 0..n {
            if c.jdir[i] != 0.0 {
                let ti = -c.jar[i] / c.jdir[i];
                if ti > t && ti < next {
                    next = ti;
                }
            }
        }
        let probe = if next.is_finite() {
            0.5 * (t + next)
        } else {
            t + 1.0
        };
        let (mut c0, mut c1) = (alpha, beta);
        for i in 0..n {
            if c.jar[i] + probe * c.jdir[i] < 0.0 {
                c0 += c.d[i] * c.jdir[i] * c.jar[i];
                c1 += c.d[i] * c.jdir[i] * c.jdir[i];
            }
        }
        let root = -c0 / c1;
        if root <= next || !root.is_finite() {
            return if root.is_finite() { root.max(t) } else { t };
        }
        t = next;
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::{forward, step_n};

    /// The primal cost's gradient at `d.qacc`, from the rows alone:
    /// `M·a − qfrc_smooth + Σᵢ Dᵢ·Jᵢᵀ·min(Jᵢa − arefᵢ, 0)` (zero exactly at the optimum, the
    /// cost being convex and continuously differentiable), relative to `|qfrc_smooth| + 1`.
    fn relative_gradient(m: &Model, d: &Data) -> f64 {
        let (nv, s) = (m.nv(), &d.scratch);
        let c = &s.con;
        let mut g = vec![0.0; nv];
        for k in 0..nv {
            g[k] = (0..nv).map(|l| s.mass[k * nv + l] * d.qacc[l]).sum::<f64>() - s.qfrc_smooth[k];
        }
        for i in 0..c.nefc {
            let jr = &c.jac[i * nv..(i + 1) * nv];
            let jar = jr.iter().zip(&d.qacc).map(|(j, a)| j * a).sum::<f64>() - c.aref[i];
            for k in 0..nv {
                g[k] += jr[k] * jar.min(0.0) / c.r[i];
            }
        }
        let scale = 1.0 + s.qfrc_smooth.iter().fold(0.0_f64, |a, f| a.max(f.abs()));
        g.iter().fold(0.0_f64, |a, x| a.max(x.abs())) / scale
    }

    #[test]
    fn newton_reaches_the_optimum_from_cold_and_warm_starts() {
        for m in [Model::hopper(), Model::walker2d()] {
            let mut d = Data::new(&m);
            let (mut cold_multi, mut solves) = (0, 0);
            for k in 0..300 {
                // A falling, kicking robot: contacts come and go, friction sticks and slips.
                for (a, u) in d.ctrl.iter_mut().enumerate() {
                    *u = (0.37 * (k * (a + 1)) as f64).sin();
                }
                step_n(&m, &mut d, 4);
                d.scratch.con.prev_n = 0;
                forward(&m, &mut d);
                if d.n_constraint_rows() == 0 {
                    continue;
                }
                solves += 1;
                let cold = d.qacc.clone();
                let cold_iters = d.solver_iterations();
                cold_multi += usize::from(cold_iters > 2);
                let g = relative_gradient(&m, &d);
                assert!(g < 1e-10, "{} step {k}: cold gradient {g:e}", m.name);
                let forces = &d.scratch.con.force[..d.n_constraint_rows()];
                assert!(forces.iter().all(|&f| f >= 0.0), "{} step {k}", m.name);
                // Warm: the same state again, the previous solve's active set as the guess.
                forward(&m, &mut d);
                assert_eq!(d.solver_iterations(), 1, "{} step {k}: warm", m.name);
                for (w, c) in d.qacc.iter().zip(&cold) {
                    assert!(
                        (w - c).abs() <= 1e-9 * (1.0 + c.abs()),
                        "{} step {k}",
                        m.name
                    );
                }
            }
            // The Newton loop and its line search ran, not only the first guess.
            assert!(
                solves > 100 && cold_multi > 0,
                "{}: {solves} {cold_multi}",
                m.name
            );
        }
    }

    #[test]
    fn fixed_and_run_time_sizes_give_the_same_bits() {
        use crate::physics::linalg::Fixed;
        let m = Model::walker2d();
        let mut d = Data::new(&m);
        for k in 0..200 {
            for (a, u) in d.ctrl.iter_mut().enumerate() {
                *u = (0.29 * (k * (a + 2)) as f64).cos();
            }
            step_n(&m, &mut d, 4);
            forward(&m, &mut d);
            let (mut fixed, mut dynamic) = (d.clone(), d.clone());
            for (e, dim) in [(&mut fixed, None), (&mut dynamic, Some(Dyn(9)))] {
                e.scratch.con.prev_n = 0;
                let s = &mut e.scratch;
                match dim {
                    None => solve_dim(&m, &e.qpos, &e.qvel, s, &mut e.qacc, Fixed::<9>),
                    Some(dim) => solve_dim(&m, &e.qpos, &e.qvel, s, &mut e.qacc, dim),
                }
            }
            assert_eq!(fixed.qacc, dynamic.qacc, "step {k}");
            assert_eq!(
                fixed.scratch.qfrc_constraint,
                dynamic.scratch.qfrc_constraint
            );
        }
    }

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
