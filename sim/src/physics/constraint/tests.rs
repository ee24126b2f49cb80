//! The tests of the constraint solver: the optimum reached, fixed and run-time sizes alike,
//! the regulariser weights against MuJoCo.

use super::*;
use crate::physics::linalg::Dyn;
use crate::physics::{forward, step_n, Data};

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
