//! The Newton solve of MuJoCo's primal problem on the rows: the region minimiser on an active
//! set (one Cholesky factorisation of `M + JᵀDJ`), the residuals, the complementarity check
//! and the exact line search.

use super::super::data::{ConstraintScratch, DataScratch};
use super::super::linalg::{chol_solve, cholesky, Dim};
use super::super::model::Model;

/// MuJoCo's primal problem on the rows built by [`build_rows`](super::rows::build_rows):
/// `min_a ½(a − a₀)ᵀM(a − a₀) + Σᵢ ½Dᵢ·min(Jᵢa − arefᵢ, 0)²`, `a₀ = M⁻¹·qfrc_smooth`,
/// `D = 1/R` (the dual of the regularised `min ½fᵀ(A+R)f + fᵀ(J·a₀ − aref)`, `f ≥ 0`; the
/// row forces are `fᵢ = −Dᵢ·min(Jᵢa − arefᵢ, 0)`), solved by Newton's method with an exact
/// line search as MuJoCo's Newton solver, to the exact optimum: on the active set `S` (rows
/// with `Jᵢa < arefᵢ`) the cost is quadratic with Hessian `H = M + Σ_S Dᵢ·JᵢᵀJᵢ` (`nv × nv`,
/// factorised by Cholesky), so each Newton step lands on the minimiser of one region's
/// quadratic, accepted when that minimiser's own active set is `S` (complementarity within
/// `m.opt.solver_tolerance`). The first guess of `S` is the rows active in the previous call
/// (by key), so one factorisation usually suffices; without a warm start it is `S = ∅`.
pub(super) fn solve_primal(m: &Model, s: &mut DataScratch, qacc: &mut [f64], dim: impl Dim) {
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
