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
//!
//! The stages, a file each: `rows.rs` assembles the rows (impedance, `solref` gains,
//! Jacobians, `R`, `aref`), `newton.rs` solves the primal problem on them, `invweight.rs`
//! computes the regulariser's weights at qpos0 for the reader.

mod invweight;
mod newton;
mod rows;
#[cfg(test)]
mod tests;

pub(crate) use invweight::invweights;

use super::data::DataScratch;
use super::linalg::{chol_solve, cholesky, with_dim, Dim};
use super::model::Model;
use newton::solve_primal;
use rows::build_rows;

/// MuJoCo's `mjMINIMP` and `mjMAXIMP`.
const MIN_IMP: f64 = 0.0001;
const MAX_IMP: f64 = 0.9999;
/// MuJoCo's `mjMINVAL`.
const MIN_VAL: f64 = 1e-15;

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
