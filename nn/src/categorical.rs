//! Categorical policy head over logits: sampling, log-probability, entropy and their
//! gradients with respect to the logits. Maths only; logits are `[batch][n]` row-major.

use rand::Rng;

/// A categorical distribution over `n` classes per sample, given unnormalised logits.
///
/// Actions are class indices stored as `f32` (exact below 2²⁴), because rollouts hold all
/// actions as `f32`. Backward functions **add** into `d_logits` (zero it first).
///
/// # Examples
/// ```
/// use llpm_nn::Categorical;
/// use rand::SeedableRng;
/// let head = Categorical::new(3);
/// let logits = [0.0f32, 1.0, -1.0];
/// let mut action = [0.0f32];
/// head.sample_into(&logits, &mut rand_chacha::ChaCha8Rng::seed_from_u64(0), &mut action);
/// let (mut logp, mut ent) = ([0.0f32], [0.0f32]);
/// head.log_prob_into(&logits, &action, &mut logp);
/// head.entropy_into(&logits, &mut ent);
/// let mut d_logits = [0.0f32; 3];
/// head.log_prob_backward(&logits, &action, &[1.0], &mut d_logits);
/// assert!(d_logits.iter().sum::<f32>().abs() < 1e-6); // softmax gradients sum to zero
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Categorical {
    n: usize,
}

/// Max logit and `ln Σ exp(logit − max)` of one row.
#[inline]
fn log_sum_exp(row: &[f32]) -> (f32, f32) {
    let max = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let sum: f32 = row.iter().map(|&l| (l - max).exp()).sum();
    (max, sum.ln())
}

impl Categorical {
    /// A head over `n` classes.
    ///
    /// # Panics
    /// If `n == 0`.
    pub fn new(n: usize) -> Self {
        assert!(n > 0, "a categorical needs at least one class");
        Self { n }
    }

    /// Number of classes.
    pub fn num_classes(&self) -> usize {
        self.n
    }

    #[track_caller]
    fn batch_of(&self, logits: &[f32]) -> usize {
        assert_eq!(
            logits.len() % self.n,
            0,
            "logits are not [batch][{}]",
            self.n
        );
        logits.len() / self.n
    }

    /// Whether `action` is a class index of this head: an integer in `0..n`.
    pub fn is_class_index(&self, action: f32) -> bool {
        action >= 0.0 && action.fract() == 0.0 && (action as usize) < self.n
    }

    /// The class of `action`, or `None` (after a debug assertion) for anything that is not
    /// a class index: callers then write NaN or skip, never clamp to a valid class.
    #[track_caller]
    fn index(&self, action: f32) -> Option<usize> {
        let valid = self.is_class_index(action);
        debug_assert!(
            valid,
            "action {action} is not a class index below {}",
            self.n
        );
        valid.then_some(action as usize)
    }

    /// Draws one class per sample by inverting the softmax CDF with one uniform draw.
    ///
    /// # Panics
    /// If `logits` is not `[batch][n]` with `action.len() == batch`.
    pub fn sample_into<R: Rng + ?Sized>(&self, logits: &[f32], rng: &mut R, action: &mut [f32]) {
        let batch = self.batch_of(logits);
        assert_eq!(action.len(), batch, "action length");
        for (row, a) in logits.chunks_exact(self.n).zip(action.iter_mut()) {
            let (max, lse) = log_sum_exp(row);
            let u = rng.random::<f32>();
            let mut cumulative = 0.0f32;
            let mut chosen = self.n - 1;
            for (k, &l) in row.iter().enumerate() {
                cumulative += (l - max - lse).exp();
                if u < cumulative {
                    chosen = k;
                    break;
                }
            }
            *a = chosen as f32;
        }
    }

    /// `log_prob[b] = logits[b][a_b] − ln Σ_k exp(logits[b][k])`.
    ///
    /// Every action must be a class index ([`Categorical::is_class_index`]); one that is not
    /// gets a NaN log-probability (and fails a debug assertion), never a clamped class.
    ///
    /// # Panics
    /// If the lengths disagree (and, in debug builds, if an action is not a class index).
    pub fn log_prob_into(&self, logits: &[f32], action: &[f32], log_prob: &mut [f32]) {
        let batch = self.batch_of(logits);
        assert_eq!(action.len(), batch, "action length");
        assert_eq!(log_prob.len(), batch, "log_prob length");
        for ((row, &a), lp) in logits
            .chunks_exact(self.n)
            .zip(action)
            .zip(log_prob.iter_mut())
        {
            let (max, lse) = log_sum_exp(row);
            *lp = match self.index(a) {
                Some(k) => row[k] - max - lse,
                None => f32::NAN,
            };
        }
    }

    /// `entropy[b] = −Σ_k p_k ln p_k` with `p = softmax(logits[b])`.
    ///
    /// # Panics
    /// If the lengths disagree.
    pub fn entropy_into(&self, logits: &[f32], entropy: &mut [f32]) {
        let batch = self.batch_of(logits);
        assert_eq!(entropy.len(), batch, "entropy length");
        for (row, h) in logits.chunks_exact(self.n).zip(entropy.iter_mut()) {
            let (max, lse) = log_sum_exp(row);
            *h = -row
                .iter()
                .map(|&l| {
                    let lp = l - max - lse;
                    lp.exp() * lp
                })
                .sum::<f32>();
        }
    }

    /// Gradient of `Σ_b d_log_prob[b] · log_prob[b]`: adds
    /// `d_log_prob[b] · (onehot(a_b) − softmax(logits[b]))` to `d_logits`.
    ///
    /// A sample whose action is not a class index adds nothing (and fails a debug
    /// assertion), as its log-probability is NaN.
    ///
    /// # Panics
    /// If the lengths disagree (and, in debug builds, if an action is not a class index).
    pub fn log_prob_backward(
        &self,
        logits: &[f32],
        action: &[f32],
        d_log_prob: &[f32],
        d_logits: &mut [f32],
    ) {
        let batch = self.batch_of(logits);
        assert_eq!(action.len(), batch, "action length");
        assert_eq!(d_log_prob.len(), batch, "d_log_prob length");
        assert_eq!(d_logits.len(), logits.len(), "d_logits length");
        for (((row, &a), &g), d_row) in logits
            .chunks_exact(self.n)
            .zip(action)
            .zip(d_log_prob)
            .zip(d_logits.chunks_exact_mut(self.n))
        {
            let Some(k) = self.index(a) else {
                continue;
            };
            let (max, lse) = log_sum_exp(row);
            for (d, &l) in d_row.iter_mut().zip(row) {
                *d -= g * (l - max - lse).exp();
            }
            d_row[k] += g;
        }
    }

    /// Gradient of `Σ_b d_entropy[b] · entropy[b]`: adds
    /// `−d_entropy[b] · p_k (ln p_k + H_b)` to `d_logits[b][k]`.
    ///
    /// # Panics
    /// If the lengths disagree.
    pub fn entropy_backward(&self, logits: &[f32], d_entropy: &[f32], d_logits: &mut [f32]) {
        let batch = self.batch_of(logits);
        assert_eq!(d_entropy.len(), batch, "d_entropy length");
        assert_eq!(d_logits.len(), logits.len(), "d_logits length");
        for ((row, &g), d_row) in logits
            .chunks_exact(self.n)
            .zip(d_entropy)
            .zip(d_logits.chunks_exact_mut(self.n))
        {
            let (max, lse) = log_sum_exp(row);
            let h: f32 = -row
                .iter()
                .map(|&l| {
                    let lp = l - max - lse;
                    lp.exp() * lp
                })
                .sum::<f32>();
            for (d, &l) in d_row.iter_mut().zip(row) {
                let lp = l - max - lse;
                *d -= g * lp.exp() * (lp + h);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use crate::mlp::tests::central_difference;

    fn ref_log_softmax(row: &[f64]) -> Vec<f64> {
        let max = row.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let lse = row.iter().map(|l| (l - max).exp()).sum::<f64>().ln() + max;
        row.iter().map(|l| l - lse).collect()
    }

    fn ref_entropy(row: &[f64]) -> f64 {
        -ref_log_softmax(row)
            .iter()
            .map(|lp| lp.exp() * lp)
            .sum::<f64>()
    }

    const LOGITS: [f32; 8] = [0.3, -1.2, 2.0, 0.1, -0.5, -0.5, 1.5, 40.0];

    #[test]
    fn log_prob_and_entropy_match_f64_reference() {
        let head = Categorical::new(4);
        let action = [2.0f32, 3.0];
        let (mut lp, mut h) = ([0.0f32; 2], [0.0f32; 2]);
        head.log_prob_into(&LOGITS, &action, &mut lp);
        head.entropy_into(&LOGITS, &mut h);
        for b in 0..2 {
            let row: Vec<f64> = LOGITS[b * 4..][..4].iter().map(|&l| l as f64).collect();
            let want = ref_log_softmax(&row)[action[b] as usize];
            assert!((lp[b] as f64 - want).abs() < 1e-6, "logp {b}");
            assert!(
                (h[b] as f64 - ref_entropy(&row)).abs() < 1e-6,
                "entropy {b}"
            );
        }
    }

    #[test]
    fn gradients_match_f64_finite_differences() {
        let head = Categorical::new(4);
        let action = [0.0f32, 1.0];
        let w_lp = [1.5f32, -0.7];
        let w_h = [0.3f32, 2.0];
        let mut d = [0.0f32; 8];
        head.log_prob_backward(&LOGITS, &action, &w_lp, &mut d);
        head.entropy_backward(&LOGITS, &w_h, &mut d);
        let loss = |l: &[f64]| -> f64 {
            (0..2)
                .map(|b| {
                    let row = &l[b * 4..][..4];
                    w_lp[b] as f64 * ref_log_softmax(row)[action[b] as usize]
                        + w_h[b] as f64 * ref_entropy(row)
                })
                .sum()
        };
        let l64: Vec<f64> = LOGITS.iter().map(|&l| l as f64).collect();
        let h = 1e-6;
        for (k, &g) in d.iter().enumerate() {
            let fd = central_difference(loss, &l64, k, h);
            let ok = (g as f64 - fd).abs() < 1e-5 * (1.0 + fd.abs());
            assert!(ok, "logit {k}: {g} vs {fd}");
        }
    }

    #[test]
    fn sampling_frequencies_follow_softmax_and_are_seeded() {
        let head = Categorical::new(3);
        let n = 60_000;
        let row = [0.0f32, 1.0, -1.0];
        let logits: Vec<f32> = (0..n).flat_map(|_| row).collect();
        let mut a = vec![0.0f32; n];
        head.sample_into(&logits, &mut ChaCha8Rng::seed_from_u64(3), &mut a);
        let p = ref_log_softmax(&[0.0, 1.0, -1.0])
            .iter()
            .map(|l| l.exp())
            .collect::<Vec<_>>();
        for (k, &p_k) in p.iter().enumerate() {
            let freq = a.iter().filter(|&&x| x == k as f32).count() as f64 / n as f64;
            assert!((freq - p_k).abs() < 0.01, "class {k}: {freq} vs {p_k}");
        }
        let mut b = vec![0.0f32; n];
        head.sample_into(&logits, &mut ChaCha8Rng::seed_from_u64(3), &mut b);
        assert_eq!(a, b);
    }

    #[test]
    #[cfg(debug_assertions)]
    #[should_panic(expected = "not a class index")]
    fn an_out_of_range_action_is_caught_by_debug_builds() {
        Categorical::new(2).log_prob_into(&[0.0, 0.0], &[2.0], &mut [0.0]);
    }

    #[test]
    #[cfg(not(debug_assertions))]
    fn an_out_of_range_action_has_a_nan_log_prob_and_no_gradient() {
        let head = Categorical::new(2);
        for bad in [2.0, -1.0, 0.5, f32::NAN, f32::INFINITY, 1e30] {
            assert!(!head.is_class_index(bad), "{bad}");
            let mut lp = [0.0f32];
            head.log_prob_into(&[0.0, 1.0], &[bad], &mut lp);
            assert!(lp[0].is_nan(), "{bad}: {lp:?}");
            let mut d = [0.0f32; 2];
            head.log_prob_backward(&[0.0, 1.0], &[bad], &[1.0], &mut d);
            assert_eq!(d, [0.0, 0.0], "{bad}");
        }
        assert!(head.is_class_index(1.0) && head.is_class_index(0.0));
    }
}
