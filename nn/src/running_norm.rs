//! Running mean and variance per feature (Chan et al.'s parallel merge, in f64), and
//! normalisation of observations into a caller's buffer.

/// Per-feature running mean and variance of observations, mergeable exactly across actors.
///
/// Statistics are kept in f64 as count, mean and `M2` (sum of squared deviations); adding a
/// batch or another `RunningNorm` uses Chan's pairwise update, so merging the statistics of
/// several actors gives those of the concatenated data (up to f64 rounding), in any grouping.
/// The variance is the population variance `M2 / count` (as gym's `RunningMeanStd`).
///
/// # Examples
/// ```
/// use llpm_nn::RunningNorm;
/// let mut a = RunningNorm::new(2);
/// a.update(&[1.0, 10.0, 3.0, 30.0]); // two samples of 2 features
/// let mut b = RunningNorm::new(2);
/// b.update(&[5.0, 50.0]);
/// a.merge(&b);
/// assert_eq!(a.count(), 3);
/// assert!((a.mean()[0] - 3.0).abs() < 1e-12);
/// let mut out = [0.0f32; 2];
/// a.normalize_into(&[3.0, 30.0], &mut out, 10.0);
/// assert!(out[0].abs() < 1e-6 && out[1].abs() < 1e-6);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct RunningNorm {
    count: u64,
    mean: Vec<f64>,
    m2: Vec<f64>,
    epsilon: f64,
    /// f32 copies for the hot path: mean and `1 / sqrt(var + epsilon)`.
    mean_f32: Vec<f32>,
    inv_std_f32: Vec<f32>,
    /// Per-feature buffers for a batch's statistics (no allocation in `update`).
    batch_mean: Vec<f64>,
    batch_m2: Vec<f64>,
}

impl RunningNorm {
    /// Empty statistics for `dim` features, with `epsilon = 1e-8` added to the variance when
    /// normalising. Until the first update, normalising is the identity.
    pub fn new(dim: usize) -> Self {
        Self::from_parts(0, vec![0.0; dim], vec![0.0; dim])
    }

    /// Statistics restored from [`RunningNorm::count`], [`RunningNorm::mean`] and
    /// [`RunningNorm::m2`] (for example received from an actor, or loaded with a policy).
    ///
    /// # Panics
    /// If `mean` and `m2` differ in length.
    pub fn from_parts(count: u64, mean: Vec<f64>, m2: Vec<f64>) -> Self {
        assert_eq!(mean.len(), m2.len(), "mean and m2 differ in length");
        let dim = mean.len();
        let mut norm = Self {
            count,
            mean,
            m2,
            epsilon: 1e-8,
            mean_f32: vec![0.0; dim],
            inv_std_f32: vec![1.0; dim],
            batch_mean: vec![0.0; dim],
            batch_m2: vec![0.0; dim],
        };
        norm.refresh();
        norm
    }

    /// Statistics from a count, means and (population) variances, e.g. as stored as f32 in
    /// a policy file.
    ///
    /// # Panics
    /// If `mean` and `var` differ in length.
    pub fn from_mean_var(count: u64, mean: &[f32], var: &[f32]) -> Self {
        assert_eq!(mean.len(), var.len(), "mean and var differ in length");
        let m2 = var.iter().map(|&v| v as f64 * count as f64).collect();
        Self::from_parts(count, mean.iter().map(|&m| m as f64).collect(), m2)
    }

    /// The same statistics with another variance floor for normalising.
    pub fn with_epsilon(mut self, epsilon: f64) -> Self {
        self.epsilon = epsilon;
        self.refresh();
        self
    }

    /// The variance floor added when normalising (see [`RunningNorm::with_epsilon`]).
    pub fn epsilon(&self) -> f64 {
        self.epsilon
    }

    /// Number of features.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Number of samples seen.
    pub fn count(&self) -> u64 {
        self.count
    }

    /// Per-feature means.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// Per-feature sums of squared deviations from the mean.
    pub fn m2(&self) -> &[f64] {
        &self.m2
    }

    /// Per-feature population variance of feature `i` (`M2 / count`; 1 before any data).
    ///
    /// # Panics
    /// If `i >= self.dim()`.
    pub fn variance(&self, i: usize) -> f64 {
        if self.count == 0 {
            1.0
        } else {
            self.m2[i] / self.count as f64
        }
    }

    /// Writes means and variances as f32 (for a policy file).
    ///
    /// # Panics
    /// If either slice's length is not `dim`.
    pub fn mean_var_into(&self, mean: &mut [f32], var: &mut [f32]) {
        assert_eq!(mean.len(), self.dim(), "mean length");
        assert_eq!(var.len(), self.dim(), "var length");
        for i in 0..self.dim() {
            mean[i] = self.mean[i] as f32;
            var[i] = self.variance(i) as f32;
        }
    }

    /// Adds a batch of samples, `[n][dim]` row-major. No allocation.
    ///
    /// # Panics
    /// If `batch.len()` is not a multiple of `dim`.
    pub fn update(&mut self, batch: &[f32]) {
        let dim = self.dim();
        if dim == 0 {
            return;
        }
        assert_eq!(batch.len() % dim, 0, "batch is not [n][{dim}]");
        let n = batch.len() / dim;
        if n == 0 {
            return;
        }
        // Two-pass batch statistics, then one pairwise merge.
        self.batch_mean.fill(0.0);
        for row in batch.chunks_exact(dim) {
            for (m, &x) in self.batch_mean.iter_mut().zip(row) {
                *m += x as f64;
            }
        }
        for m in &mut self.batch_mean {
            *m /= n as f64;
        }
        self.batch_m2.fill(0.0);
        for row in batch.chunks_exact(dim) {
            for ((s, &m), &x) in self.batch_m2.iter_mut().zip(&self.batch_mean).zip(row) {
                let d = x as f64 - m;
                *s += d * d;
            }
        }
        let (count, mean, m2) = (self.count, &mut self.mean, &mut self.m2);
        chan_merge(count, mean, m2, n as u64, &self.batch_mean, &self.batch_m2);
        self.count += n as u64;
        self.refresh();
    }

    /// Adds another normaliser's statistics (for example another actor's).
    ///
    /// # Panics
    /// If the dimensions differ.
    pub fn merge(&mut self, other: &RunningNorm) {
        assert_eq!(
            self.dim(),
            other.dim(),
            "merging normalisers of different dims"
        );
        chan_merge(
            self.count,
            &mut self.mean,
            &mut self.m2,
            other.count,
            &other.mean,
            &other.m2,
        );
        self.count += other.count;
        self.refresh();
    }

    /// `out = clamp((x − mean) / sqrt(var + epsilon), −clip, clip)` for a batch `[n][dim]`.
    /// No allocation.
    ///
    /// # Panics
    /// If `x.len() != out.len()` or the length is not a multiple of `dim`.
    pub fn normalize_into(&self, x: &[f32], out: &mut [f32], clip: f32) {
        assert_eq!(x.len(), out.len(), "x and out differ in length");
        let dim = self.dim();
        if dim == 0 {
            return;
        }
        assert_eq!(x.len() % dim, 0, "x is not [n][{dim}]");
        for (row_in, row_out) in x.chunks_exact(dim).zip(out.chunks_exact_mut(dim)) {
            for (((o, &v), &m), &s) in row_out
                .iter_mut()
                .zip(row_in)
                .zip(&self.mean_f32)
                .zip(&self.inv_std_f32)
            {
                *o = ((v - m) * s).clamp(-clip, clip);
            }
        }
    }

    /// Normalises in place, as [`RunningNorm::normalize_into`].
    ///
    /// # Panics
    /// If the length is not a multiple of `dim`.
    pub fn normalize_in_place(&self, x: &mut [f32], clip: f32) {
        let dim = self.dim();
        if dim == 0 {
            return;
        }
        assert_eq!(x.len() % dim, 0, "x is not [n][{dim}]");
        for row in x.chunks_exact_mut(dim) {
            for ((v, &m), &s) in row.iter_mut().zip(&self.mean_f32).zip(&self.inv_std_f32) {
                *v = ((*v - m) * s).clamp(-clip, clip);
            }
        }
    }

    fn refresh(&mut self) {
        for i in 0..self.dim() {
            self.mean_f32[i] = self.mean[i] as f32;
            self.inv_std_f32[i] = (1.0 / (self.variance(i) + self.epsilon).sqrt()) as f32;
        }
    }
}

/// Largest sample count a file may claim: 2^53, below which every count is exact in f64
/// (a learner at a million steps per second reaches it after 285 years).
pub(crate) const MAX_COUNT: u64 = 1 << 53;

/// Which part of stored statistics is out of range, and why.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum BadPart {
    Count,
    Mean,
    M2,
    Epsilon,
}

/// Checks statistics read from a file before they become a [`RunningNorm`]: `count` at most
/// [`MAX_COUNT`], means finite, `M2` finite and ≥ 0, `0 < epsilon ≤ 1`. Statistics that pass
/// normalise every finite observation to a finite value or a clamped one, never NaN from
/// the statistics themselves.
pub(crate) fn check_parts(
    count: u64,
    mean: &[f64],
    m2: &[f64],
    epsilon: f64,
) -> Result<(), (BadPart, String)> {
    if count > MAX_COUNT {
        return Err((BadPart::Count, format!("{count}, expected at most 2^53")));
    }
    if let Some((i, v)) = mean.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err((
            BadPart::Mean,
            format!("entry {i} is {v}, expected a finite mean"),
        ));
    }
    if let Some((i, v)) = m2
        .iter()
        .enumerate()
        .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
    {
        return Err((
            BadPart::M2,
            format!("entry {i} is {v}, expected a finite value ≥ 0"),
        ));
    }
    if !(epsilon > 0.0 && epsilon <= 1.0) {
        return Err((
            BadPart::Epsilon,
            format!("{epsilon}, expected 0 < epsilon ≤ 1"),
        ));
    }
    Ok(())
}

/// Chan et al.: statistics of A ∪ B from those of A (`n_a`, in place) and B.
fn chan_merge(
    n_a: u64,
    mean_a: &mut [f64],
    m2_a: &mut [f64],
    n_b: u64,
    mean_b: &[f64],
    m2_b: &[f64],
) {
    if n_b == 0 {
        return;
    }
    let (na, nb) = (n_a as f64, n_b as f64);
    let n = na + nb;
    for i in 0..mean_a.len() {
        let delta = mean_b[i] - mean_a[i];
        mean_a[i] += delta * nb / n;
        m2_a[i] += m2_b[i] + delta * delta * na * nb / n;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn direct_stats(data: &[f32], dim: usize) -> (Vec<f64>, Vec<f64>) {
        let n = (data.len() / dim) as f64;
        let mut mean = vec![0.0; dim];
        for row in data.chunks_exact(dim) {
            for i in 0..dim {
                mean[i] += row[i] as f64 / n;
            }
        }
        let mut var = vec![0.0; dim];
        for row in data.chunks_exact(dim) {
            for i in 0..dim {
                var[i] += (row[i] as f64 - mean[i]).powi(2) / n;
            }
        }
        (mean, var)
    }

    /// Batches of `[n][3]` samples with n in 0..20, values in a bounded range.
    fn batches() -> impl Strategy<Value = Vec<Vec<f32>>> {
        prop::collection::vec(
            (0usize..20).prop_flat_map(|n| prop::collection::vec(-1e3f32..1e3, n * 3)),
            1..6,
        )
    }

    proptest! {
        #[test]
        fn merged_actor_statistics_equal_those_of_concatenated_data(parts in batches()) {
            let dim = 3;
            let mut merged = RunningNorm::new(dim);
            let mut sequential = RunningNorm::new(dim);
            for part in &parts {
                let mut actor = RunningNorm::new(dim);
                // Each actor sees its data in two updates.
                let half = part.len() / dim / 2 * dim;
                actor.update(&part[..half]);
                actor.update(&part[half..]);
                merged.merge(&actor);
                sequential.update(part);
            }
            let all: Vec<f32> = parts.concat();
            prop_assert_eq!(merged.count() as usize, all.len() / dim);
            prop_assert_eq!(sequential.count(), merged.count());
            if !all.is_empty() {
                let (mean, var) = direct_stats(&all, dim);
                for i in 0..dim {
                    for norm in [&merged, &sequential] {
                        prop_assert!((norm.mean()[i] - mean[i]).abs() <= 1e-9 * (1.0 + mean[i].abs()));
                        prop_assert!((norm.variance(i) - var[i]).abs() <= 1e-9 * (1.0 + var[i]));
                    }
                }
            }
        }
    }

    #[test]
    fn normalizes_with_clip_and_is_identity_before_data() {
        let empty = RunningNorm::new(2);
        let mut out = [0.0f32; 2];
        empty.normalize_into(&[0.5, -2.0], &mut out, 10.0);
        assert_eq!(out, [0.5, -2.0]);

        let mut norm = RunningNorm::new(2);
        norm.update(&[0.0, 0.0, 2.0, 4.0]); // mean (1, 2), var (1, 4)
        let mut out = [0.0f32; 4];
        norm.normalize_into(&[3.0, 2.0, 1000.0, -1000.0], &mut out, 5.0);
        let mut buf = [3.0f32, 2.0, 1000.0, -1000.0];
        norm.normalize_in_place(&mut buf, 5.0);
        assert!((buf[0] - 2.0).abs() < 1e-6 && buf[1].abs() < 1e-6);
        assert_eq!([buf[2], buf[3]], [5.0, -5.0]);
        assert_eq!(out, buf);
    }

    #[test]
    fn mean_var_round_trip_through_f32() {
        let mut norm = RunningNorm::new(3);
        norm.update(&[1.0, 2.0, 3.0, 2.0, 4.0, 8.0, 0.5, -1.0, 0.0]);
        let (mut mean, mut var) = ([0.0f32; 3], [0.0f32; 3]);
        norm.mean_var_into(&mut mean, &mut var);
        let back = RunningNorm::from_mean_var(norm.count(), &mean, &var);
        for i in 0..3 {
            assert!((back.mean()[i] - norm.mean()[i]).abs() < 1e-6);
            assert!((back.variance(i) - norm.variance(i)).abs() < 1e-5);
        }
    }
}
