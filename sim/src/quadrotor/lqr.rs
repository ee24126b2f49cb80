//! [`QuadrotorLqr`]: discrete-time LQR about hover, the quadrotor expert.
// Small dense matrix code reads best with explicit indices.
#![allow(clippy::needless_range_loop)]

use super::env::Quadrotor;
use super::model::STATE_DIM;
use crate::car::wrap_angle;
use crate::env::{Env, Expert};

const N: usize = STATE_DIM;
const M: usize = 4;

type MatNN = [[f64; N]; N];
type MatNM = [[f64; M]; N];
type MatMN = [[f64; N]; M];
type MatMM = [[f64; M]; M];

/// Infinite-horizon discrete LQR about hover for [`Quadrotor`]: `u = −K x`, clipped to
/// `[−1, 1]`.
///
/// `A`, `B` are the env's exact one-period transition (RK4 sub-steps included) linearised by
/// central differences at the hover state; `P` solves the discrete algebraic Riccati
/// equation by fixed-point iteration `P ← Q + AᵀPA − AᵀPB (R + BᵀPB)⁻¹ BᵀPA` (to relative
/// change 1e-12), and `K = (R + BᵀPB)⁻¹ BᵀPA`. Reads the full state (yaw wrapped).
#[derive(Debug, Clone)]
pub struct QuadrotorLqr {
    gain: MatMN,
}

impl QuadrotorLqr {
    /// State weights `Q` (diagonal): position, velocity, roll/pitch/yaw, body rates.
    pub const Q_DIAG: [f64; N] = [4.0, 4.0, 4.0, 1.0, 1.0, 1.0, 2.0, 2.0, 2.0, 0.1, 0.1, 0.1];
    /// Input weight `R` (diagonal, per normalised rotor command).
    pub const R_DIAG: f64 = 1.0;

    /// Designs the controller for `env`'s model and control period.
    pub fn new(env: &Quadrotor) -> Self {
        let (a, b) = linearise(env);
        let mut q = [[0.0; N]; N];
        for (i, row) in q.iter_mut().enumerate() {
            row[i] = Self::Q_DIAG[i];
        }
        let mut r = [[0.0; M]; M];
        for (i, row) in r.iter_mut().enumerate() {
            row[i] = Self::R_DIAG;
        }
        let mut p = q;
        let mut gain = [[0.0; N]; M];
        for _ in 0..100_000 {
            // K = (R + BᵀPB)⁻¹ BᵀPA
            let pa = mul(&p, &a);
            let pb = mul(&p, &b);
            let btpa = tmul(&b, &pa);
            let mut s = r;
            let btpb = tmul(&b, &pb);
            for i in 0..M {
                for j in 0..M {
                    s[i][j] += btpb[i][j];
                }
            }
            gain = solve_mm(&s, &btpa);
            // P' = Q + Aᵀ P (A − B K)
            let mut acl = a;
            for i in 0..N {
                for j in 0..N {
                    for k in 0..M {
                        acl[i][j] -= b[i][k] * gain[k][j];
                    }
                }
            }
            let pacl = mul(&p, &acl);
            let mut next = q;
            for i in 0..N {
                for j in 0..N {
                    for k in 0..N {
                        next[i][j] += a[k][i] * pacl[k][j];
                    }
                }
            }
            // Symmetrise against drift.
            for i in 0..N {
                for j in 0..i {
                    let m = 0.5 * (next[i][j] + next[j][i]);
                    next[i][j] = m;
                    next[j][i] = m;
                }
            }
            let (mut diff, mut norm) = (0.0f64, 0.0f64);
            for i in 0..N {
                for j in 0..N {
                    diff = diff.max((next[i][j] - p[i][j]).abs());
                    norm = norm.max(next[i][j].abs());
                }
            }
            p = next;
            if diff <= 1e-12 * norm {
                break;
            }
        }
        Self { gain }
    }

    /// The gain `K` (`4 × 12`, rows = rotors).
    pub fn gain(&self) -> &[[f64; N]; M] {
        &self.gain
    }
}

impl Expert<Quadrotor> for QuadrotorLqr {
    fn act(&mut self, env: &Quadrotor, _obs: &[f32], action_out: &mut [f32]) {
        assert_eq!(action_out.len(), env.spec().action_dim());
        let mut x = env.physical_state();
        x[8] = wrap_angle(x[8]);
        for (out, row) in action_out.iter_mut().zip(&self.gain) {
            let u: f64 = -row.iter().zip(&x).map(|(k, x)| k * x).sum::<f64>();
            *out = u.clamp(-1.0, 1.0) as f32;
        }
    }
}

fn linearise(env: &Quadrotor) -> (MatNN, MatNM) {
    let x0 = [0.0; N];
    let u0 = [0.0; M];
    let (ex, eu) = (1e-6, 1e-6);
    let mut a = [[0.0; N]; N];
    let mut b = [[0.0; M]; N];
    for j in 0..N {
        let (mut xp, mut xm) = (x0, x0);
        xp[j] += ex;
        xm[j] -= ex;
        let (fp, fm) = (env.transition(&xp, &u0), env.transition(&xm, &u0));
        for i in 0..N {
            a[i][j] = (fp[i] - fm[i]) / (2.0 * ex);
        }
    }
    for j in 0..M {
        let (mut up, mut um) = (u0, u0);
        up[j] += eu;
        um[j] -= eu;
        let (fp, fm) = (env.transition(&x0, &up), env.transition(&x0, &um));
        for i in 0..N {
            b[i][j] = (fp[i] - fm[i]) / (2.0 * eu);
        }
    }
    (a, b)
}

/// `x·y` for `x: R×K`, `y: K×C`.
fn mul<const R: usize, const K: usize, const C: usize>(
    x: &[[f64; K]; R],
    y: &[[f64; C]; K],
) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for i in 0..R {
        for k in 0..K {
            for j in 0..C {
                out[i][j] += x[i][k] * y[k][j];
            }
        }
    }
    out
}

/// `xᵀ·y` for `x: K×R`, `y: K×C`.
fn tmul<const R: usize, const K: usize, const C: usize>(
    x: &[[f64; R]; K],
    y: &[[f64; C]; K],
) -> [[f64; C]; R] {
    let mut out = [[0.0; C]; R];
    for k in 0..K {
        for i in 0..R {
            for j in 0..C {
                out[i][j] += x[k][i] * y[k][j];
            }
        }
    }
    out
}

/// Solves `s X = rhs` (Gaussian elimination, partial pivoting) for `s: M×M`, `rhs: M×N`.
fn solve_mm(s: &MatMM, rhs: &MatMN) -> MatMN {
    let (mut s, mut x) = (*s, *rhs);
    for col in 0..M {
        let piv = (col..M)
            .max_by(|&i, &j| s[i][col].abs().total_cmp(&s[j][col].abs()))
            .unwrap();
        s.swap(col, piv);
        x.swap(col, piv);
        for row in col + 1..M {
            let f = s[row][col] / s[col][col];
            for k in col..M {
                s[row][k] -= f * s[col][k];
            }
            for k in 0..N {
                x[row][k] -= f * x[col][k];
            }
        }
    }
    for col in (0..M).rev() {
        for k in 0..N {
            let mut v = x[col][k];
            for j in col + 1..M {
                v -= s[col][j] * x[j][k];
            }
            x[col][k] = v / s[col][col];
        }
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::env::run_expert_episode;
    use crate::quadrotor::QuadrotorConfig;

    /// Fraction of seeded resets the LQR brings to hover (no termination, final position
    /// error < 0.1 m, speed < 0.1 m/s, tilt < 0.05 rad) within the episode, and the mean
    /// return.
    fn stabilised_fraction(episodes: u64) -> (f64, f64) {
        let mut env = Quadrotor::from_config(&QuadrotorConfig::default()).unwrap();
        let mut expert = QuadrotorLqr::new(&env);
        let (mut ok, mut ret) = (0, 0.0);
        for seed in 0..episodes {
            let last = run_expert_episode(&mut env, &mut expert, seed, |_, info| {
                ret += f64::from(info.task_reward);
            });
            if !last.terminated {
                let s = env.physical_state();
                let norm =
                    |r: std::ops::Range<usize>| s[r].iter().map(|x| x * x).sum::<f64>().sqrt();
                if norm(0..3) < 0.1 && norm(3..6) < 0.1 && s[6].abs().max(s[7].abs()) < 0.05 {
                    ok += 1;
                }
            }
        }
        (ok as f64 / episodes as f64, ret / episodes as f64)
    }

    #[test]
    fn solve_mm_inverts_a_known_system() {
        let s = [
            [4.0, 1.0, 0.0, 0.0],
            [1.0, 3.0, 0.0, 0.0],
            [0.0, 0.0, 2.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ];
        let mut rhs = [[0.0; N]; M];
        rhs[0][0] = 5.0;
        rhs[1][0] = 4.0;
        rhs[2][0] = 2.0;
        rhs[3][0] = -1.0;
        let x = solve_mm(&s, &rhs);
        for (v, e) in [x[0][0], x[1][0], x[2][0], x[3][0]]
            .iter()
            .zip([1.0, 1.0, 1.0, -1.0])
        {
            assert!((v - e).abs() < 1e-12);
        }
    }

    #[test]
    fn lqr_stabilises_at_least_95_percent_of_starts() {
        let (frac, ret) = stabilised_fraction(20);
        eprintln!(
            "quadrotor LQR: stabilised {:.1}% of 20 starts, mean return {ret:.2}",
            100.0 * frac
        );
        assert!(frac >= 0.95, "{frac}");
    }

    #[test]
    #[ignore = "measurement: cargo test --release -p llpm-sim -- --ignored quadrotor_lqr_200 --nocapture"]
    fn quadrotor_lqr_200_seed_measurement() {
        let (frac, ret) = stabilised_fraction(200);
        eprintln!(
            "quadrotor LQR: stabilised {:.1}% of 200 starts, mean return {ret:.2}",
            100.0 * frac
        );
        assert!(frac >= 0.95, "{frac}");
    }
}
