//! One chunk of a minibatch, on each side of the update: the policy's clipped surrogate and
//! entropy bonus ([`PolicyChunk`]) and the critic's value loss ([`CriticChunk`]) of the
//! chunk's samples, and their gradients. Chunks run in parallel; their gradients add up to
//! the minibatch's.

use llpm_nn::{Categorical, DiagGaussian, Mlp, MlpScratch, Policy, PolicyAction};

use super::samples::Samples;
use super::stats::LossStats;
use crate::config::PpoConfig;

/// Bound on `|log π(a|s) − log π_old(a|s)|` in the surrogate: the ratio stays within
/// `e^±20` (about 5·10^8), finite in `f32` with room for the sums over a minibatch.
pub(crate) const MAX_LOG_RATIO: f32 = 20.0;

/// Gradients of the policy's two parameter groups: its network and its log-std.
#[derive(Debug)]
pub(super) struct PolicyGrads {
    /// Of the actor network's parameters.
    pub actor: Vec<f32>,
    /// Of the log-std.
    pub log_std: Vec<f32>,
}

impl PolicyGrads {
    /// Zero gradients for `policy`.
    pub fn zeros(policy: &Policy) -> Self {
        Self {
            actor: vec![0.0; policy.net.num_params()],
            log_std: vec![0.0; policy.log_std.len()],
        }
    }

    /// Sets every gradient to 0.
    pub fn clear(&mut self) {
        self.actor.fill(0.0);
        self.log_std.fill(0.0);
    }

    /// Adds `other` element by element.
    pub fn add(&mut self, other: &PolicyGrads) {
        add_into(&mut self.actor, &other.actor);
        add_into(&mut self.log_std, &other.log_std);
    }
}

/// `acc[i] += x[i]`.
pub(super) fn add_into(acc: &mut [f32], x: &[f32]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a += v;
    }
}

/// What a chunk needs to know of its minibatch.
#[derive(Debug, Clone, Copy)]
pub(super) struct MinibatchInfo {
    /// Samples in the minibatch (each weighs `1 / size`).
    pub size: usize,
    /// Subtracted from the advantages (0 without advantage normalisation).
    pub adv_mean: f32,
    /// Divides the centred advantages (1 without advantage normalisation).
    pub adv_std: f32,
}

/// Copies the rows `idx` of `src` (`[n][d]`) into the front of `out`.
fn gather_rows(src: &[f32], d: usize, idx: &[usize], out: &mut [f32]) {
    for (j, &i) in idx.iter().enumerate() {
        out[j * d..(j + 1) * d].copy_from_slice(&src[i * d..(i + 1) * d]);
    }
}

/// The policy's per-chunk buffers and gradients, reused across minibatches.
#[derive(Debug)]
pub(super) struct PolicyChunk {
    x: Vec<f32>,
    act: Vec<f32>,
    logp: Vec<f32>,
    d_logp: Vec<f32>,
    ent: Vec<f32>,
    d_ent: Vec<f32>,
    d_out: Vec<f32>,
    scratch: MlpScratch,
    /// The chunk's share of the minibatch gradient, after [`PolicyChunk::compute`].
    pub grads: PolicyGrads,
    /// The chunk's share of the minibatch stats (all but `v_loss`), after
    /// [`PolicyChunk::compute`].
    pub stats: LossStats,
}

impl PolicyChunk {
    /// Buffers for up to `size` samples of `policy`.
    pub fn new(size: usize, policy: &Policy) -> Self {
        let d = policy.obs_dim();
        Self {
            x: vec![0.0; size * d],
            act: vec![0.0; size * policy.action.wire_dim()],
            logp: vec![0.0; size],
            d_logp: vec![0.0; size],
            ent: vec![0.0; size],
            d_ent: vec![0.0; size],
            d_out: vec![0.0; size * policy.action.head_dim()],
            scratch: policy.net.scratch(size),
            grads: PolicyGrads::zeros(policy),
            stats: LossStats::default(),
        }
    }

    /// Most samples the chunk holds.
    pub fn capacity(&self) -> usize {
        self.logp.len()
    }

    /// Gradients of the minibatch's policy loss (clipped surrogate, entropy bonus) restricted
    /// to the samples `idx`, each sample weighted `1 / info.size` so that the chunks'
    /// gradients add up to the minibatch's.
    pub fn compute(
        &mut self,
        policy: &Policy,
        s: &Samples,
        idx: &[usize],
        info: MinibatchInfo,
        cfg: &PpoConfig,
    ) {
        self.grads.clear();
        self.stats = LossStats::default();
        let c = idx.len();
        if c == 0 {
            return;
        }
        let d = policy.obs_dim();
        let w = policy.action.wire_dim();
        let head_dim = policy.action.head_dim();
        gather_rows(&s.obs, d, idx, &mut self.x);
        gather_rows(&s.act, w, idx, &mut self.act);
        let (x, act) = (&self.x[..c * d], &self.act[..c * w]);
        let inv_m = 1.0 / info.size as f32;

        let out = policy.net.forward(x, c, &mut self.scratch);
        let (logp, d_logp) = (&mut self.logp[..c], &mut self.d_logp[..c]);
        let d_out = &mut self.d_out[..c * head_dim];
        d_out.fill(0.0);
        match policy.action {
            PolicyAction::Continuous { act_dim } => {
                DiagGaussian::new(act_dim).log_prob_into(out, &policy.log_std, act, logp)
            }
            PolicyAction::Discrete { n } => Categorical::new(n).log_prob_into(out, act, logp),
        }
        for (j, &i) in idx.iter().enumerate() {
            let a = (s.adv[i] - info.adv_mean) / info.adv_std;
            // Clamped so that a forged behaviour log-probability (within the transport's
            // bounds) cannot make the ratio, the loss or the gradient infinite; an honest
            // ratio is within e^±1 by far, so training is unchanged.
            let log_ratio = (logp[j] - s.logp[i]).clamp(-MAX_LOG_RATIO, MAX_LOG_RATIO);
            let r = log_ratio.exp();
            let rc = r.clamp(1.0 - cfg.clip, 1.0 + cfg.clip);
            let (unclipped, clipped) = (-a * r, -a * rc);
            self.stats.pg_loss += unclipped.max(clipped) * inv_m;
            d_logp[j] = if unclipped >= clipped {
                -a * r * inv_m
            } else {
                0.0
            };
            self.stats.approx_kl += ((r - 1.0) - log_ratio) * inv_m;
            if (r - 1.0).abs() > cfg.clip {
                self.stats.clip_frac += inv_m;
            }
        }
        match policy.action {
            PolicyAction::Continuous { act_dim } => {
                let head = DiagGaussian::new(act_dim);
                let g_log_std = &mut self.grads.log_std;
                head.log_prob_backward(out, &policy.log_std, act, d_logp, d_out, g_log_std);
                if cfg.bound_coef > 0.0 {
                    // The action-bound loss: coef · Σ max(0, |μ| − 1)², each sample 1/m.
                    for (d, &mu) in d_out.iter_mut().zip(out.iter()) {
                        let excess = mu - mu.clamp(-1.0, 1.0);
                        *d += 2.0 * cfg.bound_coef * excess * inv_m;
                        self.stats.bound_loss += cfg.bound_coef * excess * excess * inv_m;
                    }
                }
                let entropy = head.entropy(&policy.log_std);
                self.stats.entropy += entropy * c as f32 * inv_m;
                head.entropy_backward(-cfg.ent_coef * c as f32 * inv_m, g_log_std);
            }
            PolicyAction::Discrete { n } => {
                let head = Categorical::new(n);
                head.log_prob_backward(out, act, d_logp, d_out);
                let ent = &mut self.ent[..c];
                head.entropy_into(out, ent);
                self.stats.entropy += ent.iter().sum::<f32>() * inv_m;
                let d_ent = &mut self.d_ent[..c];
                d_ent.fill(-cfg.ent_coef * inv_m);
                head.entropy_backward(out, d_ent, d_out);
            }
        }
        policy
            .net
            .backward(x, d_out, &mut self.scratch, &mut self.grads.actor, None);
    }
}

/// The critic's per-chunk buffers and gradient, reused across minibatches.
#[derive(Debug)]
pub(super) struct CriticChunk {
    x: Vec<f32>,
    d_v: Vec<f32>,
    scratch: MlpScratch,
    /// The chunk's share of the minibatch gradient, after [`CriticChunk::compute`].
    pub grads: Vec<f32>,
    /// The chunk's share of the minibatch's value loss, after [`CriticChunk::compute`].
    pub v_loss: f32,
}

impl CriticChunk {
    /// Buffers for up to `size` samples of `critic` on `obs_dim` observations.
    pub fn new(size: usize, obs_dim: usize, critic: &Mlp) -> Self {
        Self {
            x: vec![0.0; size * obs_dim],
            d_v: vec![0.0; size],
            scratch: critic.scratch(size),
            grads: vec![0.0; critic.num_params()],
            v_loss: 0.0,
        }
    }

    /// Most samples the chunk holds.
    pub fn capacity(&self) -> usize {
        self.d_v.len()
    }

    /// Gradients of the minibatch's (optionally clipped) squared value error restricted to
    /// the samples `idx`, each weighted `1 / size` (the minibatch's).
    pub fn compute(
        &mut self,
        critic: &Mlp,
        s: &Samples,
        idx: &[usize],
        size: usize,
        cfg: &PpoConfig,
    ) {
        self.grads.fill(0.0);
        self.v_loss = 0.0;
        let c = idx.len();
        if c == 0 {
            return;
        }
        let d = critic.sizes()[0];
        gather_rows(&s.obs, d, idx, &mut self.x);
        let x = &self.x[..c * d];
        let inv_m = 1.0 / size as f32;
        let v = critic.forward(x, c, &mut self.scratch);
        let d_v = &mut self.d_v[..c];
        for (j, &i) in idx.iter().enumerate() {
            let (ret, old) = (s.ret[i], s.value[i]);
            let err = v[j] - ret;
            let (loss, grad) = if cfg.clip_value_loss {
                let delta = (v[j] - old).clamp(-cfg.clip, cfg.clip);
                let err_c = old + delta - ret;
                let inside = (v[j] - old).abs() < cfg.clip;
                if err * err >= err_c * err_c {
                    (0.5 * err * err, err)
                } else {
                    (0.5 * err_c * err_c, if inside { err_c } else { 0.0 })
                }
            } else {
                (0.5 * err * err, err)
            };
            self.v_loss += loss * inv_m;
            d_v[j] = cfg.vf_coef * grad * inv_m;
        }
        critic.backward(x, d_v, &mut self.scratch, &mut self.grads, None);
    }
}
