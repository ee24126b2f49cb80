//! [`MlpScratch`]: the activation and gradient buffers an [`Mlp`](crate::Mlp) pass works in,
//! sized once for a maximum batch so that forward and backward never allocate.

use faer::Par;

/// Reused buffers for [`Mlp::forward`](crate::Mlp::forward) and
/// [`Mlp::backward`](crate::Mlp::backward): every layer's output for up to `max_batch`
/// samples, plus two gradient buffers.
///
/// Make one per thread with [`Mlp::scratch`](crate::Mlp::scratch); it fits any MLP of the
/// same sizes (for example the policy and its copy from a weights message). Products run
/// with [`Par::Seq`] unless [`MlpScratch::with_par`] says otherwise.
#[derive(Debug, Clone)]
pub struct MlpScratch {
    pub(crate) sizes: Vec<usize>,
    pub(crate) max_batch: usize,
    /// Batch of the last forward pass, `None` before the first.
    pub(crate) batch: Option<usize>,
    /// Layer `l`'s output (`sizes[l + 1] × max_batch`, column-major) at `act_offsets[l]`.
    pub(crate) acts: Vec<f32>,
    pub(crate) act_offsets: Vec<usize>,
    pub(crate) delta_a: Vec<f32>,
    pub(crate) delta_b: Vec<f32>,
    pub(crate) par: Par,
}

impl MlpScratch {
    /// Buffers for an MLP with widths `sizes` and batches of up to `max_batch` samples.
    pub fn new(sizes: &[usize], max_batch: usize) -> Self {
        let mut act_offsets = Vec::with_capacity(sizes.len().saturating_sub(1));
        let mut n = 0;
        for &width in sizes.iter().skip(1) {
            act_offsets.push(n);
            n += width * max_batch;
        }
        let max_width = sizes.iter().skip(1).copied().max().unwrap_or(0);
        Self {
            sizes: sizes.to_vec(),
            max_batch,
            batch: None,
            acts: vec![0.0; n],
            act_offsets,
            delta_a: vec![0.0; max_width * max_batch],
            delta_b: vec![0.0; max_width * max_batch],
            par: Par::Seq,
        }
    }

    /// The same scratch running faer's products with `par` (with faer's `rayon` feature,
    /// `Par::rayon(0)` would spread one large batch over all cores; the default is
    /// [`Par::Seq`], right wherever the caller already parallelises).
    pub fn with_par(mut self, par: Par) -> Self {
        self.par = par;
        self
    }

    /// Largest batch this scratch holds.
    pub fn max_batch(&self) -> usize {
        self.max_batch
    }

    /// Layer `l`'s activations from the last forward pass, `[batch][width]` row-major
    /// (useful for features or debugging); `None` before any forward.
    ///
    /// # Panics
    /// If `l` is not a layer index.
    pub fn activations(&self, l: usize) -> Option<&[f32]> {
        self.batch
            .map(|b| &self.acts[self.act_offsets[l]..][..self.sizes[l + 1] * b])
    }

    pub(crate) fn output(&self, num_layers: usize, batch: usize) -> &[f32] {
        &self.acts[self.act_offsets[num_layers - 1]..][..self.sizes[num_layers] * batch]
    }

    #[track_caller]
    pub(crate) fn check(&self, sizes: &[usize], batch: usize) {
        assert_eq!(
            self.sizes, sizes,
            "scratch was made for sizes {:?}, the MLP has {sizes:?}",
            self.sizes
        );
        assert!(
            batch <= self.max_batch,
            "batch {batch} exceeds the scratch's max_batch {}",
            self.max_batch
        );
    }
}
