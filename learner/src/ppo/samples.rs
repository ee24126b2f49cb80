//! Assembling an iteration: each rollout batch's values, GAE advantages and returns, and
//! normalised observations, appended to the iteration's [`Samples`].

use llpm_transport::RolloutBatch;

use llpm_nn::{Categorical, DiagGaussian, PolicyAction};

use super::chunk::MAX_LOG_RATIO;
use super::{Ppo, VALUE_BATCH};
use crate::gae::{gae_into, vtrace_into, GaeInput, Truncation};

/// The iteration's training samples, flattened over batches, steps and envs.
#[derive(Debug, Default)]
pub(super) struct Samples {
    /// Normalised observations `[n][obs_dim]`.
    pub obs: Vec<f32>,
    /// Actions as sent `[n][wire_dim]`.
    pub act: Vec<f32>,
    /// Behaviour log-probabilities.
    pub logp: Vec<f32>,
    /// GAE advantages.
    pub adv: Vec<f32>,
    /// Returns (advantage + value).
    pub ret: Vec<f32>,
    /// Critic values at collection.
    pub value: Vec<f32>,
}

impl Samples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.logp.len()
    }

    /// Removes all samples, keeping the buffers.
    pub fn clear(&mut self) {
        for v in [
            &mut self.obs,
            &mut self.act,
            &mut self.logp,
            &mut self.adv,
            &mut self.ret,
            &mut self.value,
        ] {
            v.clear();
        }
    }
}

impl Ppo {
    /// Critic values of raw observations `obs` (`[n][obs_dim]`) into `out` (`[n]`).
    fn values_into(&mut self, obs: &[f32], out: &mut Vec<f32>) {
        let d = self.policy.obs_dim();
        let n = obs.len() / d;
        self.norm_buf.resize(obs.len(), 0.0);
        self.policy.normalize_into(obs, &mut self.norm_buf);
        out.resize(n, 0.0);
        for start in (0..n).step_by(VALUE_BATCH) {
            let rows = VALUE_BATCH.min(n - start);
            let y = self.critic.forward(
                &self.norm_buf[start * d..(start + rows) * d],
                rows,
                &mut self.value_scratch,
            );
            out[start..start + rows].copy_from_slice(y);
        }
    }

    /// π(a|s) / μ(a|s) of the policy being trained against the behaviour log-probabilities
    /// of the `n` samples from `base` on (normalised already) into `self.ratio`.
    fn ratios_from(&mut self, base: usize, n: usize) {
        let d = self.policy.obs_dim();
        let w = self.policy.action.wire_dim();
        self.ratio.resize(n, 0.0);
        self.logp_buf.resize(VALUE_BATCH, 0.0);
        for start in (0..n).step_by(VALUE_BATCH) {
            let rows = VALUE_BATCH.min(n - start);
            let (lo, hi) = (base + start, base + start + rows);
            let s = &self.samples;
            let out =
                self.policy
                    .net
                    .forward(&s.obs[lo * d..hi * d], rows, &mut self.policy_scratch);
            let (act, logp) = (&s.act[lo * w..hi * w], &mut self.logp_buf[..rows]);
            match self.policy.action {
                PolicyAction::Continuous { act_dim } => {
                    DiagGaussian::new(act_dim).log_prob_into(out, &self.policy.log_std, act, logp)
                }
                PolicyAction::Discrete { n } => Categorical::new(n).log_prob_into(out, act, logp),
            }
            for (j, r) in self.ratio[start..start + rows].iter_mut().enumerate() {
                let log_ratio = (logp[j] - s.logp[lo + j]).clamp(-MAX_LOG_RATIO, MAX_LOG_RATIO);
                // A NaN (a forged behaviour log-probability) weighs nothing.
                *r = if log_ratio.is_nan() {
                    0.0
                } else {
                    log_ratio.exp()
                };
            }
        }
    }

    /// Adds one rollout batch to the iteration's samples: normalised observations, values,
    /// and GAE with `terminal_value[T][E]` for terminal states — or, for a batch collected with a
    /// policy older than `version` (and `ppo.vtrace`), V-trace's truncated form of it.
    pub(super) fn add_batch(
        &mut self,
        batch: &RolloutBatch<'_>,
        version: u64,
        terminal_value: &[f32],
    ) {
        let layout = batch.layout();
        let (t, e, d) = (layout.steps, layout.envs, layout.obs_dim);
        let te = t * e;
        let mut values = std::mem::take(&mut self.values_buf);
        self.values_into(batch.obs(), &mut values);
        let mut final_values = std::mem::take(&mut self.final_values);
        final_values.clear();
        final_values.resize(te, 0.0);
        let mut one = Vec::with_capacity(1);
        for (i, fv) in final_values.iter_mut().enumerate() {
            if batch.truncated()[i] != 0.0 {
                self.values_into(&batch.final_obs()[i * d..(i + 1) * d], &mut one);
                *fv = one[0];
            }
        }
        let s = &mut self.samples;
        let base = s.len();
        s.value.extend_from_slice(&values[..te]);
        s.logp.extend_from_slice(batch.logp());
        s.act.extend_from_slice(batch.act());
        let start = s.obs.len();
        s.obs.resize(start + te * d, 0.0);
        self.policy
            .normalize_into(&batch.obs()[..te * d], &mut self.samples.obs[start..]);
        let lagged = self.config.vtrace && batch.header().policy_version < version;
        if lagged {
            self.ratios_from(base, te);
        }
        let s = &mut self.samples;
        s.adv.resize(base + te, 0.0);
        s.ret.resize(base + te, 0.0);
        let (adv, ret) = (&mut s.adv[base..], &mut s.ret[base..]);
        let input = GaeInput {
            envs: e,
            reward: batch.reward(),
            value: &values,
            final_value: &final_values,
            terminated: batch.terminated(),
            truncated: batch.truncated(),
            terminal_value,
        };
        let (gamma, lambda) = (self.config.gamma, self.config.lambda);
        if lagged {
            let cut = Truncation {
                rho_bar: self.config.vtrace_rho_bar,
                c_bar: self.config.vtrace_c_bar,
            };
            vtrace_into(&input, &self.ratio, cut, gamma, lambda, adv, ret);
        } else {
            gae_into(&input, gamma, lambda, adv, ret);
        }
        self.values_buf = values;
        self.final_values = final_values;
    }
}
