//! Diagonal Gaussian policy head with a state-independent log-std: sampling, log-probability,
//! entropy and their gradients. Maths only; batches are `[batch][act_dim]` row-major.

use rand::Rng;

use crate::sampling::standard_normal;

const HALF_LN_TAU: f32 = 0.918_938_5; // 0.5 · ln(2π)

/// A diagonal Gaussian `N(mean, diag(exp(log_std)²))` over `act_dim` actions, where `mean`
/// comes per sample (e.g. an MLP output) and `log_std` is one vector shared by all samples.
///
/// Backward functions **add** into their gradient outputs (zero them first), so the
/// gradients of several loss terms can be summed in place; `d_log_std` sums over the batch.
///
/// # Examples
/// ```
/// use llpm_nn::DiagGaussian;
/// use rand::SeedableRng;
/// let head = DiagGaussian::new(2);
/// let (mean, log_std) = ([0.0f32, 1.0, 0.5, -0.5], [0.0f32, -1.0]); // batch of 2
/// let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
/// let mut action = [0.0f32; 4];
/// head.sample_into(&mean, &log_std, &mut rng, &mut action);
/// let mut logp = [0.0f32; 2];
/// head.log_prob_into(&mean, &log_std, &action, &mut logp);
/// let (mut d_mean, mut d_log_std) = ([0.0f32; 4], [0.0f32; 2]);
/// head.log_prob_backward(&mean, &log_std, &action, &[1.0, 1.0], &mut d_mean, &mut d_log_std);
/// assert!(head.entropy(&log_std).is_finite());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DiagGaussian {
    act_dim: usize,
}

impl DiagGaussian {
    /// A head over `act_dim` continuous actions.
    pub fn new(act_dim: usize) -> Self {
        Self { act_dim }
    }

    /// Number of action dimensions.
    pub fn act_dim(&self) -> usize {
        self.act_dim
    }

    #[track_caller]
    fn batch_of(&self, mean: &[f32], log_std: &[f32]) -> usize {
        assert_eq!(
            log_std.len(),
            self.act_dim,
            "log_std must have act_dim entries"
        );
        assert_eq!(
            mean.len() % self.act_dim.max(1),
            0,
            "mean is not [batch][act_dim]"
        );
        mean.len() / self.act_dim.max(1)
    }

    /// Draws `action = mean + exp(log_std) · ε`, `ε ~ N(0, I)`, one row per sample.
    ///
    /// # Panics
    /// If `log_std.len() != act_dim` or `mean` and `action` are not the same `[batch][act_dim]`.
    pub fn sample_into<R: Rng + ?Sized>(
        &self,
        mean: &[f32],
        log_std: &[f32],
        rng: &mut R,
        action: &mut [f32],
    ) {
        self.batch_of(mean, log_std);
        assert_eq!(action.len(), mean.len(), "action length");
        for (row_m, row_a) in mean
            .chunks_exact(self.act_dim)
            .zip(action.chunks_exact_mut(self.act_dim))
        {
            for ((a, &m), &ls) in row_a.iter_mut().zip(row_m).zip(log_std) {
                *a = m + ls.exp() * standard_normal(rng) as f32;
            }
        }
    }

    /// `log_prob[b] = Σ_i −½((a_i − μ_i)/σ_i)² − ln σ_i − ½ ln 2π` for each sample.
    ///
    /// # Panics
    /// If the slices are not `[batch][act_dim]` (and `log_prob` `[batch]`).
    pub fn log_prob_into(
        &self,
        mean: &[f32],
        log_std: &[f32],
        action: &[f32],
        log_prob: &mut [f32],
    ) {
        let batch = self.batch_of(mean, log_std);
        assert_eq!(action.len(), mean.len(), "action length");
        assert_eq!(log_prob.len(), batch, "log_prob length");
        for ((row_m, row_a), lp) in mean
            .chunks_exact(self.act_dim)
            .zip(action.chunks_exact(self.act_dim))
            .zip(log_prob.iter_mut())
        {
            let mut sum = 0.0f32;
            for ((&m, &a), &ls) in row_m.iter().zip(row_a).zip(log_std) {
                let z = (a - m) * (-ls).exp();
                sum += -0.5 * z * z - ls - HALF_LN_TAU;
            }
            *lp = sum;
        }
    }

    /// Entropy of one sample's distribution, `Σ_i ½ + ½ ln 2π + ln σ_i` (the same for every
    /// sample because the log-std does not depend on the state).
    ///
    /// # Panics
    /// If `log_std.len() != act_dim`.
    pub fn entropy(&self, log_std: &[f32]) -> f32 {
        assert_eq!(
            log_std.len(),
            self.act_dim,
            "log_std must have act_dim entries"
        );
        log_std.iter().map(|&ls| 0.5 + HALF_LN_TAU + ls).sum()
    }

    /// Gradient of `Σ_b d_log_prob[b] · log_prob[b]`: adds
    /// `d_log_prob[b] · (a − μ)/σ²` to `d_mean` (`[batch][act_dim]`) and
    /// `Σ_b d_log_prob[b] · (((a − μ)/σ)² − 1)` to `d_log_std` (`[act_dim]`).
    ///
    /// # Panics
    /// If the slices are not `[batch][act_dim]` (and `d_log_prob` `[batch]`).
    pub fn log_prob_backward(
        &self,
        mean: &[f32],
        log_std: &[f32],
        action: &[f32],
        d_log_prob: &[f32],
        d_mean: &mut [f32],
        d_log_std: &mut [f32],
    ) {
        let batch = self.batch_of(mean, log_std);
        assert_eq!(action.len(), mean.len(), "action length");
        assert_eq!(d_log_prob.len(), batch, "d_log_prob length");
        assert_eq!(d_mean.len(), mean.len(), "d_mean length");
        assert_eq!(d_log_std.len(), self.act_dim, "d_log_std length");
        for (((row_m, row_a), row_d), &g) in mean
            .chunks_exact(self.act_dim)
            .zip(action.chunks_exact(self.act_dim))
            .zip(d_mean.chunks_exact_mut(self.act_dim))
            .zip(d_log_prob)
        {
            for i in 0..self.act_dim {
                let inv_std = (-log_std[i]).exp();
                let z = (row_a[i] - row_m[i]) * inv_std;
                row_d[i] += g * z * inv_std;
                d_log_std[i] += g * (z * z - 1.0);
            }
        }
    }

    /// Gradient of `d_entropy · entropy`: adds `d_entropy` to each entry of `d_log_std`.
    ///
    /// # Panics
    /// If `d_log_std.len() != act_dim`.
    pub fn entropy_backward(&self, d_entropy: f32, d_log_std: &mut [f32]) {
        assert_eq!(d_log_std.len(), self.act_dim, "d_log_std length");
        for d in d_log_std {
            *d += d_entropy;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::mlp::tests::central_difference;

    fn ref_log_prob(mean: &[f64], log_std: &[f64], action: &[f64]) -> f64 {
        (0..mean.len())
            .map(|i| {
                let z = (action[i] - mean[i]) / log_std[i].exp();
                -0.5 * z * z - log_std[i] - 0.5 * std::f64::consts::TAU.ln()
            })
            .sum()
    }

    #[test]
    fn log_prob_and_entropy_match_closed_forms() {
        let head = DiagGaussian::new(3);
        let (mean, log_std, action) = (
            [0.1f32, -0.4, 2.0],
            [0.3f32, -0.7, 0.0],
            [0.5f32, -1.0, 2.5],
        );
        let mut lp = [0.0f32];
        head.log_prob_into(&mean, &log_std, &action, &mut lp);
        let f = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
        let want = ref_log_prob(&f(&mean), &f(&log_std), &f(&action));
        assert!((lp[0] as f64 - want).abs() < 1e-5);
        let want_h: f64 = log_std
            .iter()
            .map(|&l| 0.5 + 0.5 * std::f64::consts::TAU.ln() + l as f64)
            .sum();
        assert!((head.entropy(&log_std) as f64 - want_h).abs() < 1e-6);
    }

    #[test]
    fn log_prob_gradients_match_f64_finite_differences() {
        let head = DiagGaussian::new(2);
        let mean = [0.2f32, -0.3, 1.0, 0.5, -1.2, 0.0];
        let log_std = [-0.5f32, 0.4];
        let action = [0.9f32, 0.1, 0.3, 1.7, -1.0, -0.8];
        let w = [0.7f32, -1.3, 2.0];
        let (mut d_mean, mut d_ls) = ([0.0f32; 6], [0.0f32; 2]);
        head.log_prob_backward(&mean, &log_std, &action, &w, &mut d_mean, &mut d_ls);
        let f = |v: &[f32]| v.iter().map(|&x| x as f64).collect::<Vec<_>>();
        let (m64, ls64, a64) = (f(&mean), f(&log_std), f(&action));
        let loss = |m: &[f64], ls: &[f64]| -> f64 {
            (0..3)
                .map(|b| w[b] as f64 * ref_log_prob(&m[b * 2..][..2], ls, &a64[b * 2..][..2]))
                .sum()
        };
        let h = 1e-6;
        let ok = |g: f32, fd: f64| (g as f64 - fd).abs() < 1e-4 * (1.0 + fd.abs());
        for (k, &g) in d_mean.iter().enumerate() {
            let fd = central_difference(|m| loss(m, &ls64), &m64, k, h);
            assert!(ok(g, fd), "mean {k}: {g} vs {fd}");
        }
        for (k, &g) in d_ls.iter().enumerate() {
            let fd = central_difference(|ls| loss(&m64, ls), &ls64, k, h);
            assert!(ok(g, fd), "log_std {k}: {g} vs {fd}");
        }
        // Entropy: dH/d log_std_i = 1, scaled by d_entropy, added.
        let mut d = [0.5f32, 0.5];
        head.entropy_backward(-0.01, &mut d);
        let ent = |ls: &[f64]| {
            ls.iter()
                .map(|l| 0.5 + 0.5 * std::f64::consts::TAU.ln() + l)
                .sum::<f64>()
        };
        let fd = (ent(&[ls64[0] + h, ls64[1]]) - ent(&[ls64[0] - h, ls64[1]])) / (2.0 * h);
        assert!((d[0] as f64 - (0.5 - 0.01 * fd)).abs() < 1e-6);
    }

    #[test]
    fn samples_have_the_requested_moments_and_are_seeded() {
        let head = DiagGaussian::new(2);
        let n = 50_000;
        let mean: Vec<f32> = (0..n).flat_map(|_| [1.0f32, -2.0]).collect();
        let log_std = [0.5f32.ln(), 2.0f32.ln()];
        let mut a = vec![0.0f32; 2 * n];
        head.sample_into(&mean, &log_std, &mut ChaCha8Rng::seed_from_u64(1), &mut a);
        for i in 0..2 {
            let xs: Vec<f64> = a.iter().skip(i).step_by(2).map(|&x| x as f64).collect();
            let m = xs.iter().sum::<f64>() / n as f64;
            let s = (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n as f64).sqrt();
            assert!((m - mean[i] as f64).abs() < 0.03, "mean {m}");
            assert!((s - (log_std[i] as f64).exp()).abs() < 0.03, "std {s}");
        }
        let mut b = vec![0.0f32; 2 * n];
        head.sample_into(&mean, &log_std, &mut ChaCha8Rng::seed_from_u64(1), &mut b);
        assert_eq!(a, b);
    }
}
