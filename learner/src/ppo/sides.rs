//! The two sides of a PPO epoch. The policy's loss (clipped surrogate, entropy bonus) reads
//! only the policy, and the critic's (value error) only the critic, so each side runs its
//! epoch — every minibatch's chunks, the chunk-order sum of their gradients, the norm clip
//! and the Adam step — on its own; [`Ppo::update`](super::Ppo::update) runs the two on two
//! rayon tasks. Each side does the same float operations in the same order on 1 thread or
//! many: the same bits for any thread count.

use llpm_nn::{clip_grad_norm, Adam, Mlp, Policy};
use rayon::prelude::*;

use super::chunk::{add_into, CriticChunk, MinibatchInfo, PolicyChunk, PolicyGrads};
use super::samples::Samples;
use super::stats::LossStats;
use crate::config::PpoConfig;

/// The policy side's state for one epoch: the policy and its two optimisers, its chunks
/// and the minibatch gradient.
pub(super) struct PolicySide<'a> {
    pub policy: &'a mut Policy,
    pub adam_net: &'a mut Adam,
    pub adam_log_std: &'a mut Adam,
    pub chunks: &'a mut [PolicyChunk],
    pub grads: &'a mut PolicyGrads,
}

/// The critic side's state for one epoch: the critic, its optimiser, its chunks and the
/// minibatch gradient.
pub(super) struct CriticSide<'a> {
    pub critic: &'a mut Mlp,
    pub adam: &'a mut Adam,
    pub chunks: &'a mut [CriticChunk],
    pub grads: &'a mut [f32],
}

/// One epoch's plan, the same for both sides: the samples, their order this epoch, the
/// minibatch size and the config.
#[derive(Clone, Copy)]
pub(super) struct Epoch<'a> {
    /// The rollouts' samples.
    pub samples: &'a Samples,
    /// The samples' shuffled order.
    pub index: &'a [usize],
    /// Samples per minibatch.
    pub mb: usize,
    /// The hyperparameters.
    pub cfg: &'a PpoConfig,
}

impl<'a> Epoch<'a> {
    /// The minibatches `index[k·mb .. (k+1)·mb]` of the epoch (a short tail is left out).
    fn minibatches(&self) -> impl Iterator<Item = &'a [usize]> {
        self.index.chunks_exact(self.mb)
    }
}

/// The bounds of chunk `k` of `chunk_size` samples in a minibatch of `mb`.
fn chunk_range(k: usize, chunk_size: usize, mb: usize) -> std::ops::Range<usize> {
    (k * chunk_size).min(mb)..((k + 1) * chunk_size).min(mb)
}

/// Runs `compute` on every chunk with its share of the minibatch `idx` (chunk `k` takes
/// [`chunk_range`]`(k, chunk_size, idx.len())`), the chunks on rayon tasks: each writes only
/// its own chunk, so the order they run in changes nothing.
fn compute_chunks<C: Send>(
    chunks: &mut [C],
    chunk_size: usize,
    idx: &[usize],
    compute: impl Fn(&mut C, &[usize]) + Sync,
) {
    let mb = idx.len();
    chunks.par_iter_mut().enumerate().for_each(|(k, chunk)| {
        let r = chunk_range(k, chunk_size, mb);
        compute(chunk, &idx[r]);
    });
}

impl PolicySide<'_> {
    /// The policy's epoch `e`, minibatch by minibatch: adds each minibatch's stats to `sums`
    /// in order and returns the epoch's summed approximate KL and its number of minibatches.
    pub fn epoch(&mut self, e: Epoch<'_>, sums: &mut LossStats) -> (f32, usize) {
        let (mut kl, mut count) = (0.0f32, 0usize);
        for idx in e.minibatches() {
            let st = self.step(e.samples, idx, e.cfg);
            sums.add(&st);
            kl += st.approx_kl;
            count += 1;
        }
        (kl, count)
    }

    /// One gradient step of the policy on the minibatch `idx`; returns its summed stats.
    pub fn step(&mut self, s: &Samples, idx: &[usize], cfg: &PpoConfig) -> LossStats {
        let mb = idx.len();
        let (mut mean, mut sq) = (0.0f64, 0.0f64);
        for &i in idx {
            let a = s.adv[i] as f64;
            mean += a;
            sq += a * a;
        }
        mean /= mb as f64;
        let std = (sq / mb as f64 - mean * mean).max(0.0).sqrt();
        let info = MinibatchInfo {
            size: mb,
            adv_mean: if cfg.norm_adv { mean as f32 } else { 0.0 },
            adv_std: if cfg.norm_adv { std as f32 + 1e-8 } else { 1.0 },
        };
        let chunk_size = self.chunks[0].capacity();
        let policy = &*self.policy;
        compute_chunks(self.chunks, chunk_size, idx, |chunk, part| {
            chunk.compute(policy, s, part, info, cfg);
        });
        // Sum chunk gradients in chunk order: the same bits for any thread count.
        self.grads.clear();
        let mut stats = LossStats::default();
        for chunk in self.chunks.iter() {
            self.grads.add(&chunk.grads);
            stats.add(&chunk.stats);
        }
        // Policy and critic share no parameters, so each is clipped on its own: a large value
        // error must not scale the policy gradient down.
        let g = &mut *self.grads;
        clip_grad_norm(&mut [&mut g.actor, &mut g.log_std], cfg.max_grad_norm);
        self.adam_net.step(self.policy.net.params_mut(), &g.actor);
        self.adam_log_std.step(&mut self.policy.log_std, &g.log_std);
        stats
    }
}

impl CriticSide<'_> {
    /// The critic's epoch `e`, minibatch by minibatch: adds each minibatch's value loss to
    /// `v_loss` in order.
    pub fn epoch(&mut self, e: Epoch<'_>, v_loss: &mut f32) {
        for idx in e.minibatches() {
            *v_loss += self.step(e.samples, idx, e.cfg);
        }
    }

    /// One gradient step of the critic on the minibatch `idx`; returns its value loss.
    pub fn step(&mut self, s: &Samples, idx: &[usize], cfg: &PpoConfig) -> f32 {
        let mb = idx.len();
        let chunk_size = self.chunks[0].capacity();
        let critic = &*self.critic;
        compute_chunks(self.chunks, chunk_size, idx, |chunk, part| {
            chunk.compute(critic, s, part, mb, cfg);
        });
        self.grads.fill(0.0);
        let mut v_loss = 0.0;
        for chunk in self.chunks.iter() {
            add_into(self.grads, &chunk.grads);
            v_loss += chunk.v_loss;
        }
        clip_grad_norm(&mut [&mut *self.grads], cfg.max_grad_norm);
        self.adam.step(self.critic.params_mut(), self.grads);
        v_loss
    }
}
