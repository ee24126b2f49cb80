//! What a PPO update reports: [`PpoStats`] per update, [`LossStats`] per minibatch (and per
//! chunk of it), and the explained variance of the values.

/// Figures of one PPO update, averaged over the minibatches run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct PpoStats {
    /// Clipped surrogate loss.
    pub pg_loss: f32,
    /// Value loss (before `vf_coef`).
    pub v_loss: f32,
    /// Mean policy entropy.
    pub entropy: f32,
    /// Approximate KL `E[(r − 1) − ln r]` between the behaviour and the updated policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio left `[1 − ε, 1 + ε]`.
    pub clip_frac: f32,
    /// Explained variance of the values before the update.
    pub explained_var: f32,
    /// Learning rate used.
    pub lr: f32,
    /// Epochs run (fewer than configured when the KL target stopped them).
    pub epochs: usize,
    /// Samples in the iteration.
    pub samples: usize,
}

/// Where the wall time of one update went, in seconds.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PpoTimes {
    /// Assembling the samples: normalising, valuing, GAE or V-trace.
    pub prepare_s: f64,
    /// The epochs of gradient steps.
    pub epochs_s: f64,
    /// Absorbing the batches' observations into the normaliser.
    pub finish_s: f64,
}

/// The loss terms and diagnostics of one minibatch, each a mean over its samples; a chunk
/// holds its samples' share (each sample weighted `1 / minibatch size`), so that the chunks'
/// stats add up to the minibatch's.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(super) struct LossStats {
    /// Clipped surrogate loss.
    pub pg_loss: f32,
    /// Value loss (before `vf_coef`).
    pub v_loss: f32,
    /// Policy entropy.
    pub entropy: f32,
    /// Approximate KL between the behaviour and the current policy.
    pub approx_kl: f32,
    /// Fraction of samples whose ratio is clipped.
    pub clip_frac: f32,
    /// The action-bound loss (`ppo.bound_coef` included; 0 when it is off).
    pub bound_loss: f32,
}

impl LossStats {
    /// Adds `other` term by term.
    pub fn add(&mut self, other: &LossStats) {
        self.pg_loss += other.pg_loss;
        self.v_loss += other.v_loss;
        self.entropy += other.entropy;
        self.approx_kl += other.approx_kl;
        self.clip_frac += other.clip_frac;
        self.bound_loss += other.bound_loss;
    }
}

/// `1 − Var(returns − values) / Var(returns)`.
pub(super) fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
    let n = returns.len().max(1) as f64;
    let mean = |it: &mut dyn Iterator<Item = f64>| it.sum::<f64>() / n;
    let mr = mean(&mut returns.iter().map(|&r| r as f64));
    let vr = mean(&mut returns.iter().map(|&r| (r as f64 - mr).powi(2)));
    let md = mean(&mut returns.iter().zip(values).map(|(&r, &v)| (r - v) as f64));
    let vd = mean(
        &mut returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| ((r - v) as f64 - md).powi(2)),
    );
    if vr == 0.0 {
        0.0
    } else {
        (1.0 - vd / vr) as f32
    }
}
