//! Weight initialisation: orthogonal with gain (QR via faer), Xavier/He uniform, PyTorch's
//! `nn.Linear` default, zeros. Deterministic given the generator's state.

use faer::Mat;
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::sampling::standard_normal;

/// How a layer's weight matrix is initialised. Biases are set to zero except by
/// [`Init::TorchDefault`], which draws them as PyTorch does.
///
/// PPO's usual choice is `Orthogonal { gain: 2f32.sqrt() }` for hidden layers,
/// `Orthogonal { gain: 0.01 }` for the policy output and `Orthogonal { gain: 1.0 }` for the
/// value output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Init {
    /// A (semi-)orthogonal matrix scaled by `gain`, as `torch.nn.init.orthogonal_`: QR of a
    /// standard-normal matrix with the signs of `R`'s diagonal folded into `Q`.
    Orthogonal {
        /// Scale applied to the orthogonal matrix.
        gain: f32,
    },
    /// Uniform in `±gain·sqrt(6 / (fan_in + fan_out))` (Glorot), as `xavier_uniform_`.
    XavierUniform {
        /// Scale of the bound; 1 for linear/tanh-agnostic use, 5/3 for tanh.
        gain: f32,
    },
    /// Uniform in `±sqrt(6 / fan_in)` (He/Kaiming for ReLU), as
    /// `kaiming_uniform_(nonlinearity="relu")`.
    HeUniform,
    /// PyTorch's `nn.Linear` default: weights and biases uniform in `±1/sqrt(fan_in)`.
    TorchDefault,
    /// All zeros.
    Zeros,
}

/// Fills `weight` (an `out × in` row-major matrix, `out·in` values) and `bias` (`out` values).
///
/// # Panics
/// If `weight.len() != out * in` or `bias.len() != out`.
pub(crate) fn init_linear<R: Rng + ?Sized>(
    init: Init,
    out: usize,
    inp: usize,
    weight: &mut [f32],
    bias: &mut [f32],
    rng: &mut R,
) {
    assert_eq!(weight.len(), out * inp, "weight has the wrong length");
    assert_eq!(bias.len(), out, "bias has the wrong length");
    bias.fill(0.0);
    match init {
        Init::Orthogonal { gain } => orthogonal(out, inp, gain, weight, rng),
        Init::XavierUniform { gain } => {
            let bound = gain as f64 * (6.0 / (inp + out) as f64).sqrt();
            uniform(weight, bound, rng);
        }
        Init::HeUniform => uniform(weight, (6.0 / inp.max(1) as f64).sqrt(), rng),
        Init::TorchDefault => {
            let bound = 1.0 / (inp.max(1) as f64).sqrt();
            uniform(weight, bound, rng);
            uniform(bias, bound, rng);
        }
        Init::Zeros => weight.fill(0.0),
    }
}

fn uniform<R: Rng + ?Sized>(values: &mut [f32], bound: f64, rng: &mut R) {
    for v in values {
        *v = ((2.0 * rng.random::<f64>() - 1.0) * bound) as f32;
    }
}

/// Orthogonal `rows × cols` matrix times `gain`, written row-major into `out`.
///
/// Computed in f64: for `rows ≥ cols` the columns are orthonormal, otherwise the rows are.
fn orthogonal<R: Rng + ?Sized>(rows: usize, cols: usize, gain: f32, out: &mut [f32], rng: &mut R) {
    if rows == 0 || cols == 0 {
        return;
    }
    // As PyTorch: factor the tall orientation, then transpose back if the matrix is wide.
    let (tall_rows, tall_cols) = if rows >= cols {
        (rows, cols)
    } else {
        (cols, rows)
    };
    // Draw row-major (the order a reader of the matrix expects) into a column-major Mat.
    let mut a = Mat::<f64>::zeros(tall_rows, tall_cols);
    for i in 0..tall_rows {
        for j in 0..tall_cols {
            a[(i, j)] = standard_normal(rng);
        }
    }
    let qr = a.qr();
    let q = qr.compute_thin_Q();
    let r = qr.R();
    for j in 0..tall_cols {
        let sign = if r[(j, j)] < 0.0 { -1.0 } else { 1.0 };
        for i in 0..tall_rows {
            let v = (q[(i, j)] * sign * gain as f64) as f32;
            if rows >= cols {
                out[i * cols + j] = v;
            } else {
                // The wanted matrix is Qᵀ: element (j, i).
                out[j * cols + i] = v;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn gram(w: &[f32], rows: usize, cols: usize, by_columns: bool) -> Vec<f64> {
        let n = if by_columns { cols } else { rows };
        let mut g = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let mut s = 0.0f64;
                if by_columns {
                    for i in 0..rows {
                        s += w[i * cols + a] as f64 * w[i * cols + b] as f64;
                    }
                } else {
                    for j in 0..cols {
                        s += w[a * cols + j] as f64 * w[b * cols + j] as f64;
                    }
                }
                g[a * n + b] = s;
            }
        }
        g
    }

    #[test]
    fn orthogonal_tall_and_wide_are_orthonormal_times_gain() {
        for &(rows, cols, by_columns) in &[(64, 11, true), (3, 64, false), (16, 16, true)] {
            let mut rng = ChaCha8Rng::seed_from_u64(3);
            let gain = 1.5f32;
            let mut w = vec![0.0; rows * cols];
            let mut b = vec![1.0; rows];
            init_linear(
                Init::Orthogonal { gain },
                rows,
                cols,
                &mut w,
                &mut b,
                &mut rng,
            );
            assert!(b.iter().all(|&x| x == 0.0));
            let n = if by_columns { cols } else { rows };
            let g = gram(&w, rows, cols, by_columns);
            for a in 0..n {
                for c in 0..n {
                    let expected = if a == c { (gain * gain) as f64 } else { 0.0 };
                    assert!(
                        (g[a * n + c] - expected).abs() < 1e-5,
                        "{rows}x{cols} ({a},{c})"
                    );
                }
            }
        }
    }

    #[test]
    fn same_seed_gives_same_bits_and_other_seed_differs() {
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut w = vec![0.0; 64 * 11];
            let mut b = vec![0.0; 64];
            init_linear(
                Init::Orthogonal { gain: 1.0 },
                64,
                11,
                &mut w,
                &mut b,
                &mut rng,
            );
            w
        };
        assert_eq!(draw(1), draw(1));
        assert_ne!(draw(1), draw(2));
    }

    #[test]
    fn uniform_inits_respect_their_bounds() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let (out, inp) = (32, 20);
        let mut w = vec![0.0; out * inp];
        let mut b = vec![0.0; out];
        let cases = [
            (Init::XavierUniform { gain: 1.0 }, (6.0f64 / 52.0).sqrt()),
            (Init::HeUniform, (6.0f64 / 20.0).sqrt()),
            (Init::TorchDefault, 1.0 / 20f64.sqrt()),
        ];
        for (init, bound) in cases {
            init_linear(init, out, inp, &mut w, &mut b, &mut rng);
            let max = w.iter().fold(0.0f64, |m, &x| m.max(x.abs() as f64));
            assert!(
                max <= bound && max > 0.8 * bound,
                "{init:?}: max {max}, bound {bound}"
            );
        }
        assert!(b.iter().any(|&x| x != 0.0), "TorchDefault draws biases");
        init_linear(Init::Zeros, out, inp, &mut w, &mut b, &mut rng);
        assert!(w.iter().chain(&b).all(|&x| x == 0.0));
    }
}
