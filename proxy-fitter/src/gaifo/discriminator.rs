//! [`Discriminator`]: the trainable discriminator. Each PPO iteration it runs its minibatch
//! updates on half expert, half learner transitions (every `update_every` iterations) and,
//! with `normalize_reward`, keeps the reward's running statistics on the learner's
//! transitions.

use llpm_nn::{clip_grad_norm, Activation, Adam, AdamConfig, Init, Mlp, MlpScratch, RunningNorm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::penalty;
use super::reward::{softplus, GaifoReward};
use crate::dataset::ExpertDataset;
use crate::gaifo_config::GaifoConfig;

/// Added to the reward's running variance before its square root (`normalize_reward`), as
/// `imitation`'s `RunningNorm` does.
pub const REWARD_NORM_EPSILON: f64 = 1e-5;

/// The logistic function `1/(1 + e⁻ᶻ)`.
fn sigmoid(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

/// Figures of one round of discriminator updates.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GaifoStats {
    /// Mean binary cross-entropy.
    pub loss: f32,
    /// Mean `D` on expert transitions.
    pub d_expert: f32,
    /// Mean `D` on learner transitions.
    pub d_learner: f32,
    /// Mean gradient penalty `(γ/2)·‖∇_x z‖²` on the expert half (0 without one).
    pub grad_penalty: f32,
}

/// The trainable discriminator: the reward network, its optimizer and the expert data.
#[derive(Debug, Clone)]
pub struct Discriminator {
    pub(super) reward: GaifoReward,
    pub(super) adam: Adam,
    pub(super) config: GaifoConfig,
    pub(super) expert_s: Vec<f32>,
    pub(super) expert_next: Vec<f32>,
    pub(super) rng: ChaCha8Rng,
    pub(super) batch_s: Vec<f32>,
    pub(super) batch_next: Vec<f32>,
    pub(super) x: Vec<f32>,
    pub(super) d_z: Vec<f32>,
    pub(super) grad: Vec<f32>,
    pub(super) scratch: MlpScratch,
    /// PPO iterations seen by [`Discriminator::iteration`] (for `update_every`).
    pub(super) iterations: u64,
    /// Running statistics of the raw reward on learner transitions (`normalize_reward`).
    pub(super) reward_stats: RunningNorm,
    /// Raw rewards of an iteration's learner transitions (`normalize_reward`).
    pub(super) raw: Vec<f32>,
    /// Buffers for the gradient penalty (empty without one).
    pub(crate) penalty: penalty::PenaltyScratch,
}

impl Discriminator {
    /// A fresh discriminator on the expert transitions of `dataset`, initialised from `seed`.
    ///
    /// # Panics
    /// If `config` does not pass [`GaifoConfig::validate`] (a hidden width of 0); it never
    /// panics on one that does.
    pub fn new(dataset: &ExpertDataset, config: GaifoConfig, seed: u64) -> Self {
        let d = dataset.obs_dim();
        let (mean, inv_std) = crate::fit::expert_normalizer(dataset, 1e-3);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut sizes = vec![2 * d];
        sizes.extend(&config.hidden);
        sizes.push(1);
        let mut acts = vec![Activation::Tanh; config.hidden.len()];
        acts.push(Activation::Identity);
        let net = Mlp::with_init(&sizes, &acts, Init::XavierUniform { gain: 1.0 }, &mut rng);
        let (expert_s, expert_next) = dataset.transitions();
        let b = config.batch_size;
        let penalty = if config.grad_penalty > 0.0 {
            penalty::PenaltyScratch::new(b, 2 * d)
        } else {
            penalty::PenaltyScratch::default()
        };
        Self {
            adam: Adam::new(
                AdamConfig {
                    lr: config.lr,
                    ..AdamConfig::default()
                },
                net.num_params(),
            ),
            grad: vec![0.0; net.num_params()],
            scratch: net.scratch(2 * b),
            reward: GaifoReward {
                net,
                mean,
                inv_std,
                reward_norm: None,
            },
            expert_s,
            expert_next,
            rng,
            batch_s: vec![0.0; 2 * b * d],
            batch_next: vec![0.0; 2 * b * d],
            x: vec![0.0; 2 * b * 2 * d],
            d_z: vec![0.0; 2 * b],
            config,
            iterations: 0,
            reward_stats: RunningNorm::new(1),
            raw: Vec::new(),
            penalty,
        }
    }

    /// The current reward network.
    pub fn reward(&self) -> &GaifoReward {
        &self.reward
    }

    /// The hyperparameters.
    pub fn config(&self) -> &GaifoConfig {
        &self.config
    }

    /// Observation width (the network sees `2 · obs_dim` inputs).
    pub fn obs_dim(&self) -> usize {
        self.reward.obs_dim()
    }

    /// One PPO iteration's work on the learner's transitions of that iteration: the
    /// [`Discriminator::update`] if this iteration is one of every `update_every` (the first
    /// is), then, with `normalize_reward`, the reward's running statistics absorb the raw
    /// rewards of these transitions under the discriminator as it now is, and the reward
    /// is normalised with them. Returns the update's figures, `None` when it did not train.
    ///
    /// # Panics
    /// As [`Discriminator::update`].
    pub fn iteration(&mut self, learner_s: &[f32], learner_next: &[f32]) -> Option<GaifoStats> {
        let due = self
            .iterations
            .is_multiple_of(self.config.update_every as u64);
        self.iterations += 1;
        let stats = due.then(|| self.update(learner_s, learner_next));
        if self.config.normalize_reward {
            self.absorb_rewards(learner_s, learner_next);
        }
        stats
    }

    /// Adds the raw rewards of `(learner_s, learner_next)` to the running statistics (in
    /// chunks of the batch buffers, in order) and normalises the reward with them.
    fn absorb_rewards(&mut self, learner_s: &[f32], learner_next: &[f32]) {
        let d = self.obs_dim();
        let n = learner_s.len() / d;
        let chunk = 2 * self.config.batch_size;
        self.raw.resize(n, 0.0);
        for start in (0..n).step_by(chunk) {
            let rows = chunk.min(n - start);
            let (s, e) = (start * d, (start + rows) * d);
            self.reward.raw_rewards_with(
                &learner_s[s..e],
                &learner_next[s..e],
                &mut self.x,
                &mut self.scratch,
                &mut self.raw[start..start + rows],
            );
        }
        self.reward_stats.update(&self.raw);
        self.refresh_reward_norm();
    }

    /// The reward's `(mean, 1/std)` from the running statistics (none before any data, or
    /// without `normalize_reward`).
    pub(super) fn refresh_reward_norm(&mut self) {
        self.reward.reward_norm = (self.config.normalize_reward && self.reward_stats.count() > 0)
            .then(|| {
                let std = (self.reward_stats.variance(0) + REWARD_NORM_EPSILON).sqrt();
                (self.reward_stats.mean()[0] as f32, (1.0 / std) as f32)
            });
    }

    /// Runs `updates_per_iteration` minibatch updates now: half the batch expert
    /// transitions, half the learner's (`learner_s`, `learner_next`: `[n][obs_dim]`,
    /// `n ≥ 1`), each on the cross-entropy plus the gradient penalty if there is one.
    ///
    /// # Panics
    /// If the learner arrays are empty or of different lengths.
    pub fn update(&mut self, learner_s: &[f32], learner_next: &[f32]) -> GaifoStats {
        let d = self.reward.obs_dim();
        let b = self.config.batch_size;
        let n_learner = learner_s.len() / d;
        let n_expert = self.expert_s.len() / d;
        assert!(n_learner > 0 && learner_next.len() == learner_s.len());
        let mut stats = GaifoStats::default();
        let rounds = self.config.updates_per_iteration.max(1);
        for _ in 0..rounds {
            for j in 0..2 * b {
                let (src_s, src_n, i): (&[f32], &[f32], usize) = if j < b {
                    let i = self.rng.random_range(0..n_expert);
                    (&self.expert_s, &self.expert_next, i)
                } else {
                    (learner_s, learner_next, self.rng.random_range(0..n_learner))
                };
                self.batch_s[j * d..(j + 1) * d].copy_from_slice(&src_s[i * d..(i + 1) * d]);
                self.batch_next[j * d..(j + 1) * d].copy_from_slice(&src_n[i * d..(i + 1) * d]);
            }
            self.reward
                .inputs_into(&self.batch_s, &self.batch_next, &mut self.x);
            let z = self.reward.net.forward(&self.x, 2 * b, &mut self.scratch);
            let inv = 1.0 / b as f32;
            for (j, (&zj, dz)) in z.iter().zip(self.d_z.iter_mut()).enumerate() {
                if j < b {
                    // expert: −log σ(z) = softplus(−z)
                    stats.loss += softplus(-zj) * inv / rounds as f32;
                    stats.d_expert += sigmoid(zj) * inv / rounds as f32;
                    *dz = -sigmoid(-zj) * inv;
                } else {
                    // learner: −log(1 − σ(z)) = softplus(z)
                    stats.loss += softplus(zj) * inv / rounds as f32;
                    stats.d_learner += sigmoid(zj) * inv / rounds as f32;
                    *dz = sigmoid(zj) * inv;
                }
            }
            self.grad.fill(0.0);
            self.reward
                .net
                .backward(&self.x, &self.d_z, &mut self.scratch, &mut self.grad, None);
            if self.config.grad_penalty > 0.0 {
                stats.grad_penalty += self.add_grad_penalty(b) / rounds as f32;
            }
            clip_grad_norm(&mut [&mut self.grad[..]], 10.0);
            self.adam.step(self.reward.net.params_mut(), &self.grad);
        }
        stats
    }
}
