//! The backward pass of [`Mlp`]: parameter gradients (added into a flat buffer) and the
//! gradient with respect to the input, from the activations a forward pass left in the
//! [`MlpScratch`]. Per layer: `dZ = dA ⊙ f'(A)`, `dW += dZ·Xᵀ`, `db += Σ dZ`, `dX = Wᵀ·dZ`.

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef};

use crate::activation::{derivative_product, mul_derivative};
use crate::mlp::Mlp;
use crate::scratch::MlpScratch;

impl Mlp {
    /// Backward pass after a [`forward`](Mlp::forward) of the same `input` with `scratch`.
    ///
    /// `d_output` is `∂L/∂output` (`[batch][output_dim]`). The parameter gradient is
    /// **added** to `grad` (flat, the layout of [`Mlp::params`]; zero it first for a fresh
    /// gradient), summed over the batch. If `d_input` is given, `∂L/∂input`
    /// (`[batch][input_dim]`) is **written** to it. No allocation.
    ///
    /// # Panics
    /// If no forward ran on `scratch`, or any slice length disagrees with the batch of that
    /// forward and the MLP's sizes.
    pub fn backward(
        &self,
        input: &[f32],
        d_output: &[f32],
        scratch: &mut MlpScratch,
        grad: &mut [f32],
        d_input: Option<&mut [f32]>,
    ) {
        assert_eq!(
            grad.len(),
            self.num_params(),
            "grad must have num_params entries"
        );
        self.backward_impl(input, d_output, scratch, Some(grad), d_input);
    }

    /// Only the input gradient `∂L/∂input` (`[batch][input_dim]`, written to `d_input`) after
    /// a [`forward`](Mlp::forward) of `input`, skipping parameter gradients (for example
    /// `dV/ds` of a proxy model). No allocation.
    ///
    /// # Panics
    /// As [`Mlp::backward`].
    pub fn input_gradient(
        &self,
        input: &[f32],
        d_output: &[f32],
        scratch: &mut MlpScratch,
        d_input: &mut [f32],
    ) {
        self.backward_impl(input, d_output, scratch, None, Some(d_input));
    }

    fn backward_impl(
        &self,
        input: &[f32],
        d_output: &[f32],
        scratch: &mut MlpScratch,
        mut grad: Option<&mut [f32]>,
        d_input: Option<&mut [f32]>,
    ) {
        scratch.check(self.sizes(), 0);
        let batch = scratch
            .batch
            .expect("backward needs a forward on this scratch first");
        let num_layers = self.num_layers();
        assert_eq!(input.len(), batch * self.input_dim(), "input length");
        assert_eq!(d_output.len(), batch * self.output_dim(), "d_output length");
        if let Some(d_input) = &d_input {
            assert_eq!(d_input.len(), batch * self.input_dim(), "d_input length");
        }
        let par = scratch.par;
        let MlpScratch {
            acts,
            act_offsets,
            delta_a,
            delta_b,
            ..
        } = scratch;
        let act_of = |l: usize, width: usize| &acts[act_offsets[l]..][..width * batch];

        let mut delta: &mut [f32] = delta_a;
        let mut next: &mut [f32] = delta_b;
        let last_out = self.output_dim();
        derivative_product(
            self.activations()[num_layers - 1],
            &mut delta[..last_out * batch],
            d_output,
            act_of(num_layers - 1, last_out),
        );
        let mut d_input = d_input;
        for l in (0..num_layers).rev() {
            let (inp, out) = (self.sizes()[l], self.sizes()[l + 1]);
            let d_z = &delta[..out * batch];
            let d_z_mat = MatRef::from_column_major_slice(d_z, out, batch);
            let x = if l == 0 { input } else { act_of(l - 1, inp) };
            if let Some(grad) = grad.as_deref_mut() {
                let (g_w, g_b) = grad[self.weight_range(l).start..self.bias_range(l).end]
                    .split_at_mut(out * inp);
                // dW += dZ · Xᵀ (out × in, row-major like the weight).
                matmul(
                    MatMut::from_row_major_slice_mut(g_w, out, inp),
                    Accum::Add,
                    d_z_mat,
                    MatRef::from_column_major_slice(x, inp, batch).transpose(),
                    1.0,
                    par,
                );
                for column in d_z.chunks_exact(out) {
                    for (g, &d) in g_b.iter_mut().zip(column) {
                        *g += d;
                    }
                }
            }
            let d_x: &mut [f32] = if l > 0 {
                &mut next[..inp * batch]
            } else if let Some(d_input) = d_input.take() {
                d_input
            } else {
                break;
            };
            // dX = Wᵀ · dZ (in × batch).
            matmul(
                MatMut::from_column_major_slice_mut(d_x, inp, batch),
                Accum::Replace,
                self.weight(l).transpose(),
                d_z_mat,
                1.0,
                par,
            );
            if l > 0 {
                mul_derivative(self.activations()[l - 1], d_x, act_of(l - 1, inp));
                std::mem::swap(&mut delta, &mut next);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use crate::mlp::tests::{central_difference, close, random_mlp, random_vec, reference_loss};
    use crate::Activation;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn check_gradients_against_finite_differences(acts: &[Activation], seed: u64) {
        let sizes = [5, 7, 6, 3];
        let batch = 4;
        let mlp = random_mlp(&sizes, acts, seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed + 100);
        let x = random_vec(batch * 5, 1.5, &mut rng);
        let c = random_vec(batch * 3, 1.0, &mut rng);
        let mut scratch = mlp.scratch(batch);
        mlp.forward(&x, batch, &mut scratch);
        let mut grad = vec![0.0; mlp.num_params()];
        let mut d_x = vec![0.0; x.len()];
        mlp.backward(&x, &c, &mut scratch, &mut grad, Some(&mut d_x));

        let p64: Vec<f64> = mlp.params().iter().map(|&p| p as f64).collect();
        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        let h = 1e-5;
        let mut any_nonzero = false;
        for (k, &g) in grad.iter().enumerate() {
            let fd = central_difference(|p| reference_loss(&mlp, p, &x64, &c, batch), &p64, k, h);
            any_nonzero |= fd.abs() > 1e-3;
            assert!(close(g, fd), "{acts:?} param {k}: got {g} fd {fd}");
        }
        assert!(any_nonzero);
        for (k, &g) in d_x.iter().enumerate() {
            let fd = central_difference(|x| reference_loss(&mlp, &p64, x, &c, batch), &x64, k, h);
            assert!(close(g, fd), "{acts:?} input {k}: got {g} fd {fd}");
        }
    }

    #[test]
    fn tanh_gradients_match_f64_finite_differences() {
        use Activation::*;
        check_gradients_against_finite_differences(&[Tanh, Tanh, Identity], 1);
    }

    #[test]
    fn relu_gradients_match_f64_finite_differences() {
        use Activation::*;
        check_gradients_against_finite_differences(&[Relu, Relu, Identity], 2);
    }

    #[test]
    fn identity_and_mixed_gradients_match_f64_finite_differences() {
        use Activation::*;
        check_gradients_against_finite_differences(&[Identity, Identity, Identity], 3);
        check_gradients_against_finite_differences(&[Relu, Tanh, Tanh], 4);
    }

    #[test]
    fn single_layer_gradients_match_f64_finite_differences() {
        let mlp = random_mlp(&[4, 2], &[Activation::Tanh], 9);
        let x = [0.3f32, -0.7, 1.1, 0.2, -0.4, 0.9, 0.5, -1.3];
        let c = [1.0f32, -2.0, 0.5, 0.25];
        let mut scratch = mlp.scratch(2);
        mlp.forward(&x, 2, &mut scratch);
        let mut grad = vec![0.0; mlp.num_params()];
        mlp.backward(&x, &c, &mut scratch, &mut grad, None);
        let p64: Vec<f64> = mlp.params().iter().map(|&p| p as f64).collect();
        let x64: Vec<f64> = x.iter().map(|&v| v as f64).collect();
        for k in 0..p64.len() {
            let (mut plus, mut minus) = (p64.clone(), p64.clone());
            plus[k] += 1e-5;
            minus[k] -= 1e-5;
            let fd = (reference_loss(&mlp, &plus, &x64, &c, 2)
                - reference_loss(&mlp, &minus, &x64, &c, 2))
                / 2e-5;
            assert!(close(grad[k], fd), "param {k}: got {} fd {fd}", grad[k]);
        }
    }

    #[test]
    fn batched_forward_and_backward_equal_per_sample_passes() {
        use Activation::*;
        let mlp = random_mlp(&[11, 64, 64, 3], &[Tanh, Tanh, Identity], 7);
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let batch = 37;
        let x = random_vec(batch * 11, 2.0, &mut rng);
        let c = random_vec(batch * 3, 1.0, &mut rng);
        let mut scratch = mlp.scratch(64);
        let y = mlp.forward(&x, batch, &mut scratch).to_vec();
        let mut grad = vec![0.0; mlp.num_params()];
        let mut d_x = vec![0.0; x.len()];
        mlp.backward(&x, &c, &mut scratch, &mut grad, Some(&mut d_x));

        // The same scratch serves batch 1 (a smaller batch than before).
        let mut grad_sum = vec![0.0f64; mlp.num_params()];
        for b in 0..batch {
            let xb = &x[b * 11..][..11];
            let yb = mlp.forward(xb, 1, &mut scratch).to_vec();
            for i in 0..3 {
                assert!(
                    (yb[i] - y[b * 3 + i]).abs() <= 1e-5,
                    "sample {b} output {i}"
                );
            }
            let mut g = vec![0.0; mlp.num_params()];
            let mut dxb = vec![0.0; 11];
            mlp.backward(xb, &c[b * 3..][..3], &mut scratch, &mut g, Some(&mut dxb));
            for (s, g) in grad_sum.iter_mut().zip(&g) {
                *s += *g as f64;
            }
            for i in 0..11 {
                assert!(
                    (dxb[i] - d_x[b * 11 + i]).abs() <= 1e-5,
                    "sample {b} d_x {i}"
                );
            }
        }
        for (k, (&g, &s)) in grad.iter().zip(&grad_sum).enumerate() {
            assert!(
                (g as f64 - s).abs() <= 1e-4 + 1e-5 * s.abs(),
                "param {k}: {g} vs {s}"
            );
        }
    }

    #[test]
    fn backward_accumulates_and_input_gradient_matches_backward() {
        use Activation::*;
        let mlp = random_mlp(&[4, 8, 1], &[Tanh, Identity], 11);
        let x = [0.1f32, 0.2, -0.3, 0.4, 1.0, -1.0, 0.5, 0.0];
        let d_y = [1.0f32, -0.5];
        let mut scratch = mlp.scratch(2);
        mlp.forward(&x, 2, &mut scratch);
        let mut once = vec![0.0; mlp.num_params()];
        let mut d_x = vec![0.0; 8];
        mlp.backward(&x, &d_y, &mut scratch, &mut once, Some(&mut d_x));
        let mut twice = once.clone();
        mlp.backward(&x, &d_y, &mut scratch, &mut twice, None);
        for (a, b) in once.iter().zip(&twice) {
            assert!(
                (2.0 * a - b).abs() <= 1e-6 * (1.0 + a.abs()),
                "{a} twice gave {b}"
            );
        }
        let mut d_x_only = vec![7.0; 8];
        mlp.input_gradient(&x, &d_y, &mut scratch, &mut d_x_only);
        assert_eq!(d_x, d_x_only);
    }
}
