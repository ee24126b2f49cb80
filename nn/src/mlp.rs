//! The multilayer perceptron: layers as views into one flat parameter vector, and the
//! batched forward pass (one faer product per layer, then bias and activation in one pass)
//! that keeps activations in an [`MlpScratch`] for the backward pass (`backward.rs`).

use std::ops::Range;

use faer::linalg::matmul::matmul;
use faer::{Accum, MatMut, MatRef};
use rand::Rng;

use crate::activation::{add_bias_activate, Activation};
use crate::init::{init_linear, Init};
use crate::scratch::MlpScratch;

/// A multilayer perceptron of `Linear` layers, each followed by an [`Activation`], in `f32`.
///
/// # Layout
/// - **Batches** are flat row-major `[batch][features]` slices (the wire format of
///   rollouts): sample `b`, feature `i` is `x[b * features + i]`. In faer terms that is a
///   column-major `features × batch` matrix whose columns are samples, which is how the
///   forward pass views it, without copying.
/// - **Parameters** live in one contiguous `Vec<f32>` ([`Mlp::params`]): for each layer `l`
///   in order, its weight `out × in` **row-major** (exactly PyTorch's `nn.Linear.weight`
///   bytes), then its bias (`out`). [`Mlp::weight_range`] and [`Mlp::bias_range`] locate
///   them; gradients and optimizer moments use the same layout, so an Adam step or a gradient
///   all-reduce is one loop and a weights message is one copy.
/// - Layer `l` maps `sizes[l]` inputs to `sizes[l + 1]` outputs.
///
/// Forward and backward never allocate: they work in an [`MlpScratch`] made once for a
/// maximum batch and reused for any batch up to it. An `Mlp` is `Sync`, so rayon tasks can
/// share it, each with its own scratch and gradient buffer.
///
/// # Examples
/// ```
/// use llpm_nn::{Activation, Init, Mlp};
/// use rand::SeedableRng;
/// use rand_chacha::ChaCha8Rng;
///
/// // 3 inputs -> 16 tanh -> 2 linear outputs, orthogonal init from a seed.
/// let mut rng = ChaCha8Rng::seed_from_u64(42);
/// let acts = [Activation::Tanh, Activation::Identity];
/// let mlp = Mlp::with_init(&[3, 16, 2], &acts, Init::Orthogonal { gain: 1.0 }, &mut rng);
/// let mut scratch = mlp.scratch(8); // any batch up to 8
///
/// // A batch of 4 samples, row-major [batch][features].
/// let x: Vec<f32> = (0..4 * 3).map(|k| k as f32 * 0.1).collect();
/// let y = mlp.forward(&x, 4, &mut scratch);
/// assert_eq!(y.len(), 4 * 2);
///
/// // Loss = sum of outputs: dL/dy = 1. Gradients accumulate into `grad`.
/// let d_y = vec![1.0f32; 4 * 2];
/// let mut grad = vec![0.0f32; mlp.num_params()];
/// let mut d_x = vec![0.0f32; 4 * 3];
/// mlp.backward(&x, &d_y, &mut scratch, &mut grad, Some(&mut d_x));
/// assert!(grad[mlp.bias_range(1)].iter().all(|&g| g == 4.0)); // 4 samples
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Mlp {
    sizes: Vec<usize>,
    activations: Vec<Activation>,
    /// Start of each layer's weight in `params`; `offsets[num_layers]` is `params.len()`.
    offsets: Vec<usize>,
    params: Vec<f32>,
}

/// A read-only view of one layer of an [`Mlp`]: `y = activation(weight · x + bias)`.
#[derive(Debug, Clone, Copy)]
pub struct Linear<'a> {
    /// `out × in` weight (a row-major view into the parameter vector).
    pub weight: MatRef<'a, f32>,
    /// `out` biases.
    pub bias: &'a [f32],
    /// The activation applied after the affine map.
    pub activation: Activation,
}

impl Linear<'_> {
    /// Number of inputs.
    pub fn in_features(&self) -> usize {
        self.weight.ncols()
    }

    /// Number of outputs.
    pub fn out_features(&self) -> usize {
        self.weight.nrows()
    }
}

impl Mlp {
    /// An MLP with all parameters zero; `sizes` lists the widths from input to output and
    /// `activations[l]` follows layer `l`.
    ///
    /// # Panics
    /// If `sizes` has fewer than 2 entries, any size is 0, or
    /// `activations.len() != sizes.len() - 1`.
    pub fn new(sizes: &[usize], activations: &[Activation]) -> Self {
        assert!(
            sizes.len() >= 2,
            "an MLP needs at least an input and an output size"
        );
        assert!(
            sizes.iter().all(|&s| s > 0),
            "layer sizes must be positive: {sizes:?}"
        );
        assert_eq!(
            activations.len(),
            sizes.len() - 1,
            "need one activation per layer ({} layers)",
            sizes.len() - 1
        );
        let mut offsets = Vec::with_capacity(sizes.len());
        let mut n = 0;
        for w in sizes.windows(2) {
            offsets.push(n);
            n += w[1] * w[0] + w[1];
        }
        offsets.push(n);
        Self {
            sizes: sizes.to_vec(),
            activations: activations.to_vec(),
            offsets,
            params: vec![0.0; n],
        }
    }

    /// An MLP whose every layer is initialised with `init` (biases zero except for
    /// [`Init::TorchDefault`]), drawing from `rng` layer by layer. Use a seeded
    /// `rand_chacha::ChaCha8Rng` for reproducible weights.
    ///
    /// # Panics
    /// As [`Mlp::new`].
    pub fn with_init<R: Rng + ?Sized>(
        sizes: &[usize],
        activations: &[Activation],
        init: Init,
        rng: &mut R,
    ) -> Self {
        let mut mlp = Self::new(sizes, activations);
        for l in 0..mlp.num_layers() {
            mlp.init_layer(l, init, rng);
        }
        mlp
    }

    /// An MLP with the given flat parameters (layout as [`Mlp::params`]).
    ///
    /// # Panics
    /// As [`Mlp::new`], and if `params.len()` is not the parameter count of that shape.
    pub fn from_params(sizes: &[usize], activations: &[Activation], params: Vec<f32>) -> Self {
        let mut mlp = Self::new(sizes, activations);
        assert_eq!(
            params.len(),
            mlp.params.len(),
            "parameter vector length does not match sizes {sizes:?}"
        );
        mlp.params = params;
        mlp
    }

    /// Re-initialises layer `l` (for example the policy output with a small gain).
    ///
    /// # Panics
    /// If `l >= self.num_layers()`.
    pub fn init_layer<R: Rng + ?Sized>(&mut self, l: usize, init: Init, rng: &mut R) {
        let (inp, out) = (self.sizes[l], self.sizes[l + 1]);
        let (w, b) = self.params[self.offsets[l]..self.offsets[l + 1]].split_at_mut(out * inp);
        init_linear(init, out, inp, w, b, rng);
    }

    /// Widths from input to output (`num_layers + 1` entries).
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }

    /// One activation per layer.
    pub fn activations(&self) -> &[Activation] {
        &self.activations
    }

    /// Number of `Linear` layers.
    pub fn num_layers(&self) -> usize {
        self.activations.len()
    }

    /// Input features per sample.
    pub fn input_dim(&self) -> usize {
        self.sizes[0]
    }

    /// Output features per sample.
    pub fn output_dim(&self) -> usize {
        self.sizes[self.sizes.len() - 1]
    }

    /// Total number of parameters (weights and biases of all layers).
    pub fn num_params(&self) -> usize {
        self.params.len()
    }

    /// All parameters, flat (see the layout in the type's docs).
    pub fn params(&self) -> &[f32] {
        &self.params
    }

    /// All parameters, flat and writable (an optimizer step writes here).
    pub fn params_mut(&mut self) -> &mut [f32] {
        &mut self.params
    }

    /// Copies `params` in (for example a received weights message).
    ///
    /// # Panics
    /// If `params.len() != self.num_params()`.
    pub fn set_params(&mut self, params: &[f32]) {
        self.params.copy_from_slice(params);
    }

    /// A zero vector with one entry per parameter: a gradient buffer in the layout of
    /// [`Mlp::params`].
    pub fn zeros_like_params(&self) -> Vec<f32> {
        vec![0.0; self.params.len()]
    }

    /// The parameter vector, consuming the MLP.
    pub fn into_params(self) -> Vec<f32> {
        self.params
    }

    /// Where layer `l`'s weight (`out × in` row-major) sits in the flat vector.
    ///
    /// # Panics
    /// If `l >= self.num_layers()`.
    pub fn weight_range(&self, l: usize) -> Range<usize> {
        let start = self.offsets[l];
        start..start + self.sizes[l + 1] * self.sizes[l]
    }

    /// Where layer `l`'s bias (`out`) sits in the flat vector.
    ///
    /// # Panics
    /// If `l >= self.num_layers()`.
    pub fn bias_range(&self, l: usize) -> Range<usize> {
        self.weight_range(l).end..self.offsets[l + 1]
    }

    /// A view of layer `l`.
    ///
    /// # Panics
    /// If `l >= self.num_layers()`.
    pub fn layer(&self, l: usize) -> Linear<'_> {
        Linear {
            weight: self.weight(l),
            bias: &self.params[self.bias_range(l)],
            activation: self.activations[l],
        }
    }

    /// Layer `l`'s weight and bias, writable.
    ///
    /// # Panics
    /// If `l >= self.num_layers()`.
    pub fn layer_mut(&mut self, l: usize) -> (MatMut<'_, f32>, &mut [f32]) {
        let (inp, out) = (self.sizes[l], self.sizes[l + 1]);
        let (w, b) = self.params[self.offsets[l]..self.offsets[l + 1]].split_at_mut(out * inp);
        (MatMut::from_row_major_slice_mut(w, out, inp), b)
    }

    pub(crate) fn weight(&self, l: usize) -> MatRef<'_, f32> {
        MatRef::from_row_major_slice(
            &self.params[self.weight_range(l)],
            self.sizes[l + 1],
            self.sizes[l],
        )
    }

    /// A scratch for this MLP's shape and batches of up to `max_batch` samples
    /// (single-threaded faer products; see [`MlpScratch::with_par`]).
    pub fn scratch(&self, max_batch: usize) -> MlpScratch {
        MlpScratch::new(&self.sizes, max_batch)
    }

    /// Batched forward pass: `input` is `[batch][input_dim]` row-major; returns the output
    /// `[batch][output_dim]` row-major, which lives in `scratch` until its next use.
    ///
    /// Every layer's activations are kept in `scratch` for a following
    /// [`backward`](Mlp::backward) or [`input_gradient`](Mlp::input_gradient).
    /// No allocation.
    ///
    /// # Panics
    /// If `input.len() != batch * input_dim`, `batch > scratch.max_batch()`, or `scratch`
    /// was made for another shape.
    pub fn forward<'s>(
        &self,
        input: &[f32],
        batch: usize,
        scratch: &'s mut MlpScratch,
    ) -> &'s [f32] {
        scratch.check(&self.sizes, batch);
        assert_eq!(
            input.len(),
            batch * self.input_dim(),
            "input must be [batch = {batch}][{}] row-major",
            self.input_dim()
        );
        let par = scratch.par;
        for l in 0..self.num_layers() {
            let (inp, out) = (self.sizes[l], self.sizes[l + 1]);
            let start = scratch.act_offsets[l];
            let (before, after) = scratch.acts.split_at_mut(start);
            let x = if l == 0 {
                input
            } else {
                &before[scratch.act_offsets[l - 1]..][..inp * batch]
            };
            let y = &mut after[..out * batch];
            matmul(
                MatMut::from_column_major_slice_mut(y, out, batch),
                Accum::Replace,
                self.weight(l),
                MatRef::from_column_major_slice(x, inp, batch),
                1.0,
                par,
            );
            add_bias_activate(self.activations[l], y, &self.params[self.bias_range(l)]);
        }
        scratch.batch = Some(batch);
        scratch.output(self.num_layers(), batch)
    }

    /// Forward pass that copies the output into the caller's `out` (`[batch][output_dim]`).
    ///
    /// # Panics
    /// As [`Mlp::forward`], and if `out.len() != batch * output_dim`.
    pub fn forward_into(
        &self,
        input: &[f32],
        batch: usize,
        scratch: &mut MlpScratch,
        out: &mut [f32],
    ) {
        out.copy_from_slice(self.forward(input, batch, scratch));
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// f64 reference forward of one sample, exact tanh, no faer.
    pub(crate) fn reference_forward(mlp: &Mlp, params: &[f64], x: &[f64]) -> Vec<f64> {
        let mut h = x.to_vec();
        for l in 0..mlp.num_layers() {
            let (inp, out) = (mlp.sizes()[l], mlp.sizes()[l + 1]);
            let w = &params[mlp.weight_range(l)];
            let b = &params[mlp.bias_range(l)];
            h = (0..out)
                .map(|i| {
                    let z = b[i] + (0..inp).map(|j| w[i * inp + j] * h[j]).sum::<f64>();
                    match mlp.activations()[l] {
                        Activation::Tanh => z.tanh(),
                        Activation::Relu => z.max(0.0),
                        Activation::Identity => z,
                    }
                })
                .collect();
        }
        h
    }

    /// L = Σ_b Σ_i c[b][i] · y[b][i] in f64.
    pub(crate) fn reference_loss(
        mlp: &Mlp,
        params: &[f64],
        x: &[f64],
        c: &[f32],
        batch: usize,
    ) -> f64 {
        let (n_in, n_out) = (mlp.input_dim(), mlp.output_dim());
        (0..batch)
            .map(|b| {
                let y = reference_forward(mlp, params, &x[b * n_in..][..n_in]);
                y.iter()
                    .zip(&c[b * n_out..][..n_out])
                    .map(|(y, &c)| y * c as f64)
                    .sum::<f64>()
            })
            .sum()
    }

    pub(crate) fn random_vec(n: usize, scale: f32, rng: &mut ChaCha8Rng) -> Vec<f32> {
        (0..n).map(|_| rng.random_range(-scale..scale)).collect()
    }

    pub(crate) fn random_mlp(sizes: &[usize], acts: &[Activation], seed: u64) -> Mlp {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut mlp = Mlp::with_init(sizes, acts, Init::XavierUniform { gain: 1.2 }, &mut rng);
        // Non-zero biases so that they matter in the checks.
        for l in 0..mlp.num_layers() {
            let r = mlp.bias_range(l);
            for p in &mut mlp.params_mut()[r] {
                *p = rng.random_range(-0.3..0.3);
            }
        }
        mlp
    }

    pub(crate) fn close(got: f32, want: f64) -> bool {
        (got as f64 - want).abs() <= 2e-4 + 2e-3 * want.abs()
    }

    /// `(f(x + h·e_k) − f(x − h·e_k)) / 2h`: the central difference of `f` along `x[k]`.
    pub(crate) fn central_difference(
        f: impl Fn(&[f64]) -> f64,
        x: &[f64],
        k: usize,
        h: f64,
    ) -> f64 {
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[k] += h;
        minus[k] -= h;
        (f(&plus) - f(&minus)) / (2.0 * h)
    }

    #[test]
    fn forward_matches_f64_reference() {
        use Activation::*;
        let mlp = random_mlp(&[11, 64, 64, 3], &[Tanh, Relu, Identity], 5);
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let batch = 9;
        let x = random_vec(batch * 11, 2.0, &mut rng);
        let mut scratch = mlp.scratch(batch);
        let y = mlp.forward(&x, batch, &mut scratch).to_vec();
        let p64: Vec<f64> = mlp.params().iter().map(|&p| p as f64).collect();
        for b in 0..batch {
            let x64: Vec<f64> = x[b * 11..][..11].iter().map(|&v| v as f64).collect();
            let want = reference_forward(&mlp, &p64, &x64);
            for i in 0..3 {
                assert!(
                    (y[b * 3 + i] as f64 - want[i]).abs() < 1e-4,
                    "sample {b} output {i}"
                );
            }
        }
    }

    #[test]
    fn same_seed_same_weights_and_layout_matches_ranges() {
        use Activation::*;
        let make = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            Mlp::with_init(
                &[3, 5, 2],
                &[Tanh, Identity],
                Init::Orthogonal { gain: 1.0 },
                &mut rng,
            )
        };
        assert_eq!(make(1), make(1));
        assert_ne!(make(1), make(2));
        let mlp = make(1);
        assert_eq!(mlp.num_params(), 3 * 5 + 5 + 5 * 2 + 2);
        assert_eq!(mlp.weight_range(0), 0..15);
        assert_eq!(mlp.bias_range(0), 15..20);
        assert_eq!(mlp.weight_range(1), 20..30);
        assert_eq!(mlp.bias_range(1), 30..32);
        let layer = mlp.layer(1);
        assert_eq!((layer.out_features(), layer.in_features()), (2, 5));
        // Row-major out × in: element (i, j) at i * in + j.
        assert_eq!(layer.weight[(1, 3)], mlp.params()[20 + 5 + 3]);
    }

    #[test]
    fn mlp_and_scratch_can_cross_threads() {
        fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<Mlp>();
        assert_send_sync::<MlpScratch>();
    }

    #[test]
    #[should_panic(expected = "scratch was made for sizes")]
    fn scratch_of_another_shape_panics() {
        let mlp = Mlp::new(&[2, 3], &[Activation::Identity]);
        let other = Mlp::new(&[2, 4], &[Activation::Identity]);
        let mut scratch = other.scratch(1);
        mlp.forward(&[0.0; 2], 1, &mut scratch);
    }

    #[test]
    #[should_panic(expected = "max_batch")]
    fn forward_beyond_max_batch_panics() {
        let mlp = Mlp::new(&[2, 2], &[Activation::Identity]);
        let mut scratch = mlp.scratch(1);
        mlp.forward(&[0.0; 4], 2, &mut scratch);
    }
}
