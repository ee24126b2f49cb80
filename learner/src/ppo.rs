//! PPO, top to bottom: assemble the iteration's rollouts (normalise, value, GAE: `samples.rs`),
//! then epochs × minibatches of the clipped surrogate, value loss and entropy bonus, gradients
//! computed in parallel over fixed-size chunks (`chunk.rs`), one global-norm clip and an Adam
//! step per network. The policy and the critic share no parameters and neither loss reads the
//! other network, so each epoch runs the policy's side and the critic's side on two rayon
//! tasks (`sides.rs`); the figures of each update in `stats.rs`.

mod chunk;
mod samples;
mod sides;
mod stats;
#[cfg(test)]
mod tests;

use std::time::Instant;

use llpm_nn::{Activation, Adam, AdamConfig, Init, Mlp, MlpScratch, Policy, PolicyAction};
use llpm_transport::RolloutBatch;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::PpoConfig;
use chunk::{CriticChunk, PolicyChunk, PolicyGrads};
use samples::Samples;
use sides::{CriticSide, Epoch, PolicySide};
use stats::{explained_variance, LossStats};
pub use stats::{PpoStats, PpoTimes};

/// The PPO learner: policy, critic, their optimizers, and all reused buffers.
#[derive(Debug)]
pub struct Ppo {
    /// Hyperparameters.
    pub config: PpoConfig,
    /// The policy being trained (its normaliser is the learner's running statistics).
    pub policy: Policy,
    /// The value network on normalised observations.
    pub critic: Mlp,
    adam_actor: Adam,
    adam_log_std: Adam,
    adam_critic: Adam,
    rng: ChaCha8Rng,
    updates: u64,
    samples: Samples,
    policy_chunks: Vec<PolicyChunk>,
    critic_chunks: Vec<CriticChunk>,
    policy_grads: PolicyGrads,
    critic_grads: Vec<f32>,
    times: PpoTimes,
    value_scratch: MlpScratch,
    norm_buf: Vec<f32>,
    /// Per observation entry, the range the running normaliser's input is clipped to
    /// ([`Ppo::clip_observations_to`]); empty: no clipping.
    obs_range: Vec<(f32, f32)>,
    /// The clipped observations of one batch.
    clip_buf: Vec<f32>,
    values_buf: Vec<f32>,
    final_values: Vec<f32>,
    policy_scratch: MlpScratch,
    logp_buf: Vec<f32>,
    ratio: Vec<f32>,
    index: Vec<usize>,
}

/// Everything of a [`Ppo`] that its future updates depend on, besides its [`PpoConfig`]:
/// the networks (with the log-std and the observation statistics), the three Adam states,
/// the minibatch-shuffling RNG and the update counter. A checkpoint stores exactly this;
/// the learner's buffers are not part of it, as every update overwrites them before use.
#[derive(Debug, Clone, PartialEq)]
pub struct PpoState {
    /// The policy: actor network, log-std, observation normaliser and clip.
    pub policy: Policy,
    /// The value network.
    pub critic: Mlp,
    /// Adam state of the actor network's parameters.
    pub adam_actor: Adam,
    /// Adam state of the log-std.
    pub adam_log_std: Adam,
    /// Adam state of the critic's parameters.
    pub adam_critic: Adam,
    /// The RNG that shuffles minibatches.
    pub rng: ChaCha8Rng,
    /// Number of updates done.
    pub updates: u64,
}

/// Rows per critic forward when valuing a batch.
const VALUE_BATCH: usize = 1024;

impl Ppo {
    /// A fresh learner for `obs_dim` observations and `action`, initialised from `seed`.
    ///
    /// # Panics
    /// If `config` does not pass [`PpoConfig::validate`] (a hidden width of 0), or `obs_dim`
    /// or the action's width is 0; it never panics otherwise, nor do its updates.
    pub fn new(obs_dim: usize, action: PolicyAction, config: PpoConfig, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut policy = Policy::new(obs_dim, action, &config.hidden, Activation::Tanh, &mut rng);
        policy.log_std.fill(config.log_std_init);
        let mut sizes = vec![obs_dim];
        sizes.extend(&config.hidden);
        sizes.push(1);
        let mut acts = vec![Activation::Tanh; config.hidden.len()];
        acts.push(Activation::Identity);
        let mut critic = Mlp::new(&sizes, &acts);
        for l in 0..critic.num_layers() {
            let gain = if l + 1 == critic.num_layers() {
                1.0
            } else {
                2f32.sqrt()
            };
            critic.init_layer(l, Init::Orthogonal { gain }, &mut rng);
        }
        let adam = |n| {
            Adam::new(
                AdamConfig {
                    lr: config.lr,
                    eps: 1e-5,
                    ..AdamConfig::default()
                },
                n,
            )
        };
        let n_chunks = config.minibatch_size.div_ceil(config.chunk_size.max(1));
        let chunk = config.chunk_size.max(1).min(config.minibatch_size.max(1));
        let policy_chunks = (0..n_chunks)
            .map(|_| PolicyChunk::new(chunk, &policy))
            .collect();
        let critic_chunks = (0..n_chunks)
            .map(|_| CriticChunk::new(chunk, obs_dim, &critic))
            .collect();
        let policy_scratch = policy.net.scratch(VALUE_BATCH);
        Self {
            adam_actor: adam(policy.net.num_params()),
            adam_log_std: adam(policy.log_std.len()),
            adam_critic: adam(critic.num_params()),
            policy_grads: PolicyGrads::zeros(&policy),
            critic_grads: vec![0.0; critic.num_params()],
            times: PpoTimes::default(),
            value_scratch: critic.scratch(VALUE_BATCH),
            policy,
            critic,
            config,
            rng,
            updates: 0,
            samples: Samples::default(),
            policy_chunks,
            critic_chunks,
            norm_buf: Vec::new(),
            obs_range: Vec::new(),
            clip_buf: Vec::new(),
            values_buf: Vec::new(),
            final_values: Vec::new(),
            policy_scratch,
            logp_buf: Vec::new(),
            ratio: Vec::new(),
            index: Vec::new(),
        }
    }

    /// Clips each observation entry to its `(low, high)` range before it reaches the
    /// running normaliser (one range per entry of the policy's input; empty: no clipping).
    /// Values within their ranges pass unchanged, so results are the same bits.
    ///
    /// # Panics
    /// If `ranges` is neither empty nor one per observation entry.
    pub fn clip_observations_to(&mut self, ranges: Vec<(f32, f32)>) {
        assert!(
            ranges.is_empty() || ranges.len() == self.policy.obs_dim(),
            "{} observation ranges for {} observation entries",
            ranges.len(),
            self.policy.obs_dim()
        );
        self.obs_range = ranges;
    }

    /// Number of updates done.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Where the last [`update`](Ppo::update)'s wall time went.
    pub fn last_times(&self) -> PpoTimes {
        self.times
    }

    /// A copy of the training state (for a checkpoint).
    pub fn state(&self) -> PpoState {
        PpoState {
            policy: self.policy.clone(),
            critic: self.critic.clone(),
            adam_actor: self.adam_actor.clone(),
            adam_log_std: self.adam_log_std.clone(),
            adam_critic: self.adam_critic.clone(),
            rng: self.rng.clone(),
            updates: self.updates,
        }
    }

    /// Replaces the training state (restoring a checkpoint); the configuration and buffers
    /// stay. A learner built with [`Ppo::new`] for the same shapes and config, given the
    /// [`state`](Ppo::state) of another, then updates exactly as that other would.
    ///
    /// # Panics
    /// If the action space, a network's sizes or activations, or an optimiser's length
    /// differ from this learner's.
    pub fn set_state(&mut self, state: PpoState) {
        assert_eq!(state.policy.action, self.policy.action, "action space");
        for (name, new, old) in [
            ("policy", &state.policy.net, &self.policy.net),
            ("critic", &state.critic, &self.critic),
        ] {
            assert_eq!(new.sizes(), old.sizes(), "{name} sizes");
            assert_eq!(new.activations(), old.activations(), "{name} activations");
        }
        assert_eq!(
            state.policy.log_std.len(),
            self.policy.log_std.len(),
            "log-std"
        );
        assert_eq!(
            state.policy.obs_norm.dim(),
            self.policy.obs_dim(),
            "normaliser"
        );
        for (name, adam, n) in [
            ("actor", &state.adam_actor, self.policy.net.num_params()),
            ("log-std", &state.adam_log_std, self.policy.log_std.len()),
            ("critic", &state.adam_critic, self.critic.num_params()),
        ] {
            assert_eq!(adam.first_moment().len(), n, "{name} optimiser length");
        }
        self.policy = state.policy;
        self.critic = state.critic;
        self.adam_actor = state.adam_actor;
        self.adam_log_std = state.adam_log_std;
        self.adam_critic = state.adam_critic;
        self.rng = state.rng;
        self.updates = state.updates;
    }

    /// One PPO update on the iteration's batches, collected with policy `version` (the one
    /// being trained) or an older one: those older get V-trace advantages (`ppo.vtrace`).
    ///
    /// `terminal_values` holds, for every step of every batch in order (`Σ T·E`), the value
    /// of the terminal state an episode ended in there (read only where `terminated` is set;
    /// see [`GaeInput`](crate::GaeInput)); `progress` in [0, 1] is the fraction of the run
    /// done, for learning-rate annealing. Afterwards the observation statistics absorb the
    /// batches' observations, for the next iteration.
    ///
    /// # Panics
    /// If `terminal_values` is not as long as the batches' steps.
    pub fn update(
        &mut self,
        batches: &[RolloutBatch<'_>],
        version: u64,
        terminal_values: &[f32],
        progress: f32,
    ) -> PpoStats {
        let prepare = Instant::now();
        self.samples.clear();
        let mut at = 0;
        for batch in batches {
            let te = batch.layout().steps * batch.layout().envs;
            let values = terminal_values
                .get(at..at + te)
                .expect("a terminal value for every step of every batch");
            self.add_batch(batch, version, values);
            at += te;
        }
        assert_eq!(
            at,
            terminal_values.len(),
            "terminal values of other batches"
        );
        let n = self.samples.len();
        let mut stats = PpoStats {
            samples: n,
            explained_var: explained_variance(&self.samples.value, &self.samples.ret),
            ..PpoStats::default()
        };
        let lr = if self.config.anneal_lr {
            self.config.lr * (1.0 - progress).clamp(0.0, 1.0)
        } else {
            self.config.lr
        };
        stats.lr = lr;
        self.times.prepare_s = prepare.elapsed().as_secs_f64();
        let epochs = Instant::now();
        for adam in [
            &mut self.adam_actor,
            &mut self.adam_log_std,
            &mut self.adam_critic,
        ] {
            adam.set_lr(lr);
        }
        self.index.clear();
        self.index.extend(0..n);
        let mb = self.config.minibatch_size.min(n).max(1);
        let mut minibatches = 0usize;
        let (mut sums, mut v_loss) = (LossStats::default(), 0.0f32);
        for _epoch in 0..self.config.epochs {
            self.index.shuffle(&mut self.rng);
            let (mut policy, mut critic, epoch) = self.sides(mb);
            let ((epoch_kl, epoch_mbs), ()) = rayon::join(
                || policy.epoch(epoch, &mut sums),
                || critic.epoch(epoch, &mut v_loss),
            );
            minibatches += epoch_mbs;
            stats.epochs += 1;
            if self.config.target_kl > 0.0
                && epoch_mbs > 0
                && epoch_kl / epoch_mbs as f32 > self.config.target_kl
            {
                break;
            }
        }
        sums.v_loss = v_loss;
        self.times.epochs_s = epochs.elapsed().as_secs_f64();
        let finish = Instant::now();
        let m = minibatches.max(1) as f32;
        stats.pg_loss = sums.pg_loss / m;
        stats.v_loss = sums.v_loss / m;
        stats.entropy = sums.entropy / m;
        stats.approx_kl = sums.approx_kl / m;
        stats.clip_frac = sums.clip_frac / m;
        for batch in batches {
            let te = batch.layout().steps * batch.layout().envs;
            let obs = &batch.obs()[..te * batch.layout().obs_dim];
            if self.obs_range.is_empty() {
                self.policy.obs_norm.update(obs);
            } else {
                // A value beyond its range (which validation should have refused) moves the
                // statistics no further than the range's edge.
                self.clip_buf.clear();
                let ranges = self.obs_range.iter().cycle();
                let clipped = obs
                    .iter()
                    .zip(ranges)
                    .map(|(&v, &(lo, hi))| v.clamp(lo, hi));
                self.clip_buf.extend(clipped);
                self.policy.obs_norm.update(&self.clip_buf);
            }
        }
        self.updates += 1;
        self.times.finish_s = finish.elapsed().as_secs_f64();
        stats
    }

    /// The policy's and the critic's sides of an epoch, borrowed apart, and what both read:
    /// the epoch of minibatches of `mb` over the samples in the shuffled index, and the config.
    fn sides(&mut self, mb: usize) -> (PolicySide<'_>, CriticSide<'_>, Epoch<'_>) {
        (
            PolicySide {
                policy: &mut self.policy,
                adam_net: &mut self.adam_actor,
                adam_log_std: &mut self.adam_log_std,
                chunks: &mut self.policy_chunks,
                grads: &mut self.policy_grads,
            },
            CriticSide {
                critic: &mut self.critic,
                adam: &mut self.adam_critic,
                chunks: &mut self.critic_chunks,
                grads: &mut self.critic_grads,
            },
            Epoch {
                samples: &self.samples,
                index: &self.index,
                mb,
                cfg: &self.config,
            },
        )
    }
}
