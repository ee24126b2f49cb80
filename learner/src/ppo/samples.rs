//! Assembling an iteration: each rollout batch's values, GAE advantages and returns, and
//! normalised observations, appended to the iteration's [`Samples`].

use llpm_transport::RolloutBatch;

use super::{Ppo, VALUE_BATCH};
use crate::gae::{gae_into, GaeInput};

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

    /// Adds one rollout batch to the iteration's samples: values, GAE with
    /// `terminal_value` for terminal states, normalised observations.
    pub(super) fn add_batch(&mut self, batch: &RolloutBatch<'_>, terminal_value: f32) {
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
        s.adv.resize(base + te, 0.0);
        s.ret.resize(base + te, 0.0);
        let (adv, ret) = (&mut s.adv[base..], &mut s.ret[base..]);
        gae_into(
            &GaeInput {
                envs: e,
                reward: batch.reward(),
                value: &values,
                final_value: &final_values,
                terminated: batch.terminated(),
                truncated: batch.truncated(),
                terminal_value,
            },
            self.config.gamma,
            self.config.lambda,
            adv,
            ret,
        );
        s.value.extend_from_slice(&values[..te]);
        s.logp.extend_from_slice(batch.logp());
        s.act.extend_from_slice(batch.act());
        let start = s.obs.len();
        s.obs.resize(start + te * d, 0.0);
        self.policy
            .normalize_into(&batch.obs()[..te * d], &mut s.obs[start..]);
        self.values_buf = values;
        self.final_values = final_values;
    }
}
