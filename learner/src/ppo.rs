//! PPO, top to bottom: assemble the iteration's rollouts (normalise, value, GAE), then
//! epochs × minibatches of the clipped surrogate, value loss and entropy bonus, gradients
//! computed in parallel over fixed-size chunks, one global-norm clip and an Adam step.

use llpm_nn::{
    clip_grad_norm, Activation, Adam, AdamConfig, Categorical, DiagGaussian, Init, Mlp, MlpScratch,
    Policy, PolicyAction,
};
use llpm_transport::RolloutBatch;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use crate::config::PpoConfig;
use crate::gae::{gae_into, GaeInput};

/// Figures of one PPO update, averaged over the minibatches run.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct UpdateStats {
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

/// The iteration's training samples, flattened over batches, steps and envs.
#[derive(Debug, Default)]
struct Samples {
    obs: Vec<f32>,
    act: Vec<f32>,
    logp: Vec<f32>,
    adv: Vec<f32>,
    ret: Vec<f32>,
    value: Vec<f32>,
}

impl Samples {
    fn len(&self) -> usize {
        self.logp.len()
    }
    fn clear(&mut self) {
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

/// Per-chunk buffers and gradients, reused across minibatches.
#[derive(Debug)]
struct Chunk {
    x: Vec<f32>,
    act: Vec<f32>,
    logp: Vec<f32>,
    d_logp: Vec<f32>,
    ent: Vec<f32>,
    d_ent: Vec<f32>,
    d_out: Vec<f32>,
    d_v: Vec<f32>,
    actor: MlpScratch,
    critic: MlpScratch,
    g_actor: Vec<f32>,
    g_log_std: Vec<f32>,
    g_critic: Vec<f32>,
    stats: [f32; 5],
}

/// What a chunk needs to know of its minibatch.
#[derive(Debug, Clone, Copy)]
struct MinibatchInfo {
    size: usize,
    adv_mean: f32,
    adv_std: f32,
}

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
    chunks: Vec<Chunk>,
    g_actor: Vec<f32>,
    g_log_std: Vec<f32>,
    g_critic: Vec<f32>,
    value_scratch: MlpScratch,
    norm_buf: Vec<f32>,
    values_buf: Vec<f32>,
    final_values: Vec<f32>,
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

const VALUE_BATCH: usize = 1024;

impl Ppo {
    /// A fresh learner for `obs_dim` observations and `action`, initialised from `seed`.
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
        let head = action.head_dim();
        let wire = action.wire_dim();
        let chunks = (0..n_chunks)
            .map(|_| Chunk {
                x: vec![0.0; chunk * obs_dim],
                act: vec![0.0; chunk * wire],
                logp: vec![0.0; chunk],
                d_logp: vec![0.0; chunk],
                ent: vec![0.0; chunk],
                d_ent: vec![0.0; chunk],
                d_out: vec![0.0; chunk * head],
                d_v: vec![0.0; chunk],
                actor: policy.net.scratch(chunk),
                critic: critic.scratch(chunk),
                g_actor: vec![0.0; policy.net.num_params()],
                g_log_std: vec![0.0; policy.log_std.len()],
                g_critic: vec![0.0; critic.num_params()],
                stats: [0.0; 5],
            })
            .collect();
        Self {
            adam_actor: adam(policy.net.num_params()),
            adam_log_std: adam(policy.log_std.len()),
            adam_critic: adam(critic.num_params()),
            g_actor: vec![0.0; policy.net.num_params()],
            g_log_std: vec![0.0; policy.log_std.len()],
            g_critic: vec![0.0; critic.num_params()],
            value_scratch: critic.scratch(VALUE_BATCH),
            policy,
            critic,
            config,
            rng,
            updates: 0,
            samples: Samples::default(),
            chunks,
            norm_buf: Vec::new(),
            values_buf: Vec::new(),
            final_values: Vec::new(),
            index: Vec::new(),
        }
    }

    /// Number of updates done.
    pub fn updates(&self) -> u64 {
        self.updates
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
    fn add_batch(&mut self, batch: &RolloutBatch<'_>, terminal_value: f32) {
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

    /// One PPO update on the iteration's batches (all collected with the current policy).
    ///
    /// `terminal_value` is the value of a terminal state (see [`GaeInput`]); `progress` in
    /// [0, 1] is the fraction of the run done, for learning-rate annealing. Afterwards the
    /// observation statistics absorb the batches' observations, for the next iteration.
    pub fn update(
        &mut self,
        batches: &[RolloutBatch<'_>],
        terminal_value: f32,
        progress: f32,
    ) -> UpdateStats {
        self.samples.clear();
        for batch in batches {
            self.add_batch(batch, terminal_value);
        }
        let n = self.samples.len();
        let mut stats = UpdateStats {
            samples: n,
            explained_var: explained_variance(&self.samples.value, &self.samples.ret),
            ..UpdateStats::default()
        };
        let lr = if self.config.anneal_lr {
            self.config.lr * (1.0 - progress).clamp(0.0, 1.0)
        } else {
            self.config.lr
        };
        stats.lr = lr;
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
        let mut sums = [0.0f32; 5];
        for _epoch in 0..self.config.epochs {
            self.index.shuffle(&mut self.rng);
            let mut epoch_kl = 0.0;
            let mut epoch_mbs = 0usize;
            let mut start = 0;
            while start + mb <= n {
                let s = self.minibatch_step(start, mb);
                for (acc, v) in sums.iter_mut().zip(s) {
                    *acc += v;
                }
                epoch_kl += s[3];
                epoch_mbs += 1;
                minibatches += 1;
                start += mb;
            }
            stats.epochs += 1;
            if self.config.target_kl > 0.0
                && epoch_mbs > 0
                && epoch_kl / epoch_mbs as f32 > self.config.target_kl
            {
                break;
            }
        }
        let m = minibatches.max(1) as f32;
        stats.pg_loss = sums[0] / m;
        stats.v_loss = sums[1] / m;
        stats.entropy = sums[2] / m;
        stats.approx_kl = sums[3] / m;
        stats.clip_frac = sums[4] / m;
        for batch in batches {
            let te = batch.layout().steps * batch.layout().envs;
            self.policy
                .obs_norm
                .update(&batch.obs()[..te * batch.layout().obs_dim]);
        }
        self.updates += 1;
        stats
    }

    /// Gradient step on the minibatch `index[start..start + mb]`; returns its summed stats.
    fn minibatch_step(&mut self, start: usize, mb: usize) -> [f32; 5] {
        let idx = &self.index[start..start + mb];
        let (mut mean, mut sq) = (0.0f64, 0.0f64);
        for &i in idx {
            let a = self.samples.adv[i] as f64;
            mean += a;
            sq += a * a;
        }
        mean /= mb as f64;
        let std = (sq / mb as f64 - mean * mean).max(0.0).sqrt();
        let info = MinibatchInfo {
            size: mb,
            adv_mean: if self.config.norm_adv {
                mean as f32
            } else {
                0.0
            },
            adv_std: if self.config.norm_adv {
                std as f32 + 1e-8
            } else {
                1.0
            },
        };
        let chunk_size = self.chunks[0].logp.len();
        let (policy, critic, samples, config) =
            (&self.policy, &self.critic, &self.samples, &self.config);
        self.chunks
            .par_iter_mut()
            .enumerate()
            .for_each(|(k, chunk)| {
                let lo = (k * chunk_size).min(mb);
                let hi = ((k + 1) * chunk_size).min(mb);
                chunk.compute(policy, critic, samples, &idx[lo..hi], info, config);
            });
        // Sum chunk gradients in chunk order: the same bits for any thread count.
        self.g_actor.fill(0.0);
        self.g_log_std.fill(0.0);
        self.g_critic.fill(0.0);
        let mut stats = [0.0f32; 5];
        for chunk in &self.chunks {
            add_into(&mut self.g_actor, &chunk.g_actor);
            add_into(&mut self.g_log_std, &chunk.g_log_std);
            add_into(&mut self.g_critic, &chunk.g_critic);
            for (s, v) in stats.iter_mut().zip(chunk.stats) {
                *s += v;
            }
        }
        // Policy and critic share no parameters, so each is clipped on its own: a large value
        // error must not scale the policy gradient down.
        clip_grad_norm(
            &mut [&mut self.g_actor, &mut self.g_log_std],
            self.config.max_grad_norm,
        );
        clip_grad_norm(&mut [&mut self.g_critic], self.config.max_grad_norm);
        self.adam_actor
            .step(self.policy.net.params_mut(), &self.g_actor);
        self.adam_log_std
            .step(&mut self.policy.log_std, &self.g_log_std);
        self.adam_critic
            .step(self.critic.params_mut(), &self.g_critic);
        stats
    }
}

fn add_into(acc: &mut [f32], x: &[f32]) {
    for (a, &v) in acc.iter_mut().zip(x) {
        *a += v;
    }
}

/// `1 − Var(returns − values) / Var(returns)`.
fn explained_variance(values: &[f32], returns: &[f32]) -> f32 {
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

impl Chunk {
    /// Gradients of the minibatch loss restricted to the samples `idx`, each sample weighted
    /// `1 / info.size` so that the chunks' gradients add up to the minibatch's.
    fn compute(
        &mut self,
        policy: &Policy,
        critic: &Mlp,
        s: &Samples,
        idx: &[usize],
        info: MinibatchInfo,
        cfg: &PpoConfig,
    ) {
        self.g_actor.fill(0.0);
        self.g_log_std.fill(0.0);
        self.g_critic.fill(0.0);
        self.stats = [0.0; 5];
        let c = idx.len();
        if c == 0 {
            return;
        }
        let d = policy.obs_dim();
        let w = policy.action.wire_dim();
        let head_dim = policy.action.head_dim();
        for (j, &i) in idx.iter().enumerate() {
            self.x[j * d..(j + 1) * d].copy_from_slice(&s.obs[i * d..(i + 1) * d]);
            self.act[j * w..(j + 1) * w].copy_from_slice(&s.act[i * w..(i + 1) * w]);
        }
        let (x, act) = (&self.x[..c * d], &self.act[..c * w]);
        let inv_m = 1.0 / info.size as f32;

        // Policy: clipped surrogate and entropy bonus.
        let out = policy.net.forward(x, c, &mut self.actor);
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
            let log_ratio = logp[j] - s.logp[i];
            let r = log_ratio.exp();
            let rc = r.clamp(1.0 - cfg.clip, 1.0 + cfg.clip);
            let (unclipped, clipped) = (-a * r, -a * rc);
            self.stats[0] += unclipped.max(clipped) * inv_m;
            d_logp[j] = if unclipped >= clipped {
                -a * r * inv_m
            } else {
                0.0
            };
            self.stats[3] += ((r - 1.0) - log_ratio) * inv_m;
            if (r - 1.0).abs() > cfg.clip {
                self.stats[4] += inv_m;
            }
        }
        match policy.action {
            PolicyAction::Continuous { act_dim } => {
                let head = DiagGaussian::new(act_dim);
                head.log_prob_backward(
                    out,
                    &policy.log_std,
                    act,
                    d_logp,
                    d_out,
                    &mut self.g_log_std,
                );
                let entropy = head.entropy(&policy.log_std);
                self.stats[2] += entropy * c as f32 * inv_m;
                head.entropy_backward(-cfg.ent_coef * c as f32 * inv_m, &mut self.g_log_std);
            }
            PolicyAction::Discrete { n } => {
                let head = Categorical::new(n);
                head.log_prob_backward(out, act, d_logp, d_out);
                let ent = &mut self.ent[..c];
                head.entropy_into(out, ent);
                self.stats[2] += ent.iter().sum::<f32>() * inv_m;
                let d_ent = &mut self.d_ent[..c];
                d_ent.fill(-cfg.ent_coef * inv_m);
                head.entropy_backward(out, d_ent, d_out);
            }
        }
        policy
            .net
            .backward(x, d_out, &mut self.actor, &mut self.g_actor, None);

        // Critic: (optionally clipped) squared error.
        let v = critic.forward(x, c, &mut self.critic);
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
            self.stats[1] += loss * inv_m;
            d_v[j] = cfg.vf_coef * grad * inv_m;
        }
        critic.backward(x, d_v, &mut self.critic, &mut self.g_critic, None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(n: usize, d: usize, w: usize, discrete: bool) -> Samples {
        let f = |i: usize, k: f32| ((i as f32 * 12.9898 + k).sin() * 43758.547).fract();
        Samples {
            obs: (0..n * d).map(|i| f(i, 1.0) * 2.0 - 1.0).collect(),
            act: (0..n * w)
                .map(|i| {
                    if discrete {
                        (i % 3) as f32
                    } else {
                        f(i, 2.0) * 2.0 - 1.0
                    }
                })
                .collect(),
            logp: (0..n).map(|i| -1.0 - f(i, 3.0)).collect(),
            adv: (0..n).map(|i| f(i, 4.0) * 2.0 - 1.0).collect(),
            ret: (0..n).map(|i| f(i, 5.0)).collect(),
            value: (0..n).map(|i| f(i, 6.0) * 0.8).collect(),
        }
    }

    /// The minibatch loss recomputed from scratch in f64-accumulated f32, for finite differences.
    fn total_loss(ppo: &mut Ppo, s: &Samples, idx: &[usize], info: MinibatchInfo) -> f32 {
        let chunk = &mut ppo.chunks[0];
        chunk.compute(&ppo.policy, &ppo.critic, s, idx, info, &ppo.config);
        let c = &ppo.config;
        chunk.stats[0] + c.vf_coef * chunk.stats[1] - c.ent_coef * chunk.stats[2]
    }

    /// Parameter `p` of the actor (0), the log-std (1) or the critic (2).
    fn param_mut(ppo: &mut Ppo, which: usize, p: usize) -> &mut f32 {
        match which {
            0 => &mut ppo.policy.net.params_mut()[p],
            1 => &mut ppo.policy.log_std[p],
            _ => &mut ppo.critic.params_mut()[p],
        }
    }

    fn check_gradients(action: PolicyAction) {
        let config = PpoConfig {
            hidden: vec![8],
            minibatch_size: 6,
            chunk_size: 6,
            ent_coef: 0.05,
            clip: 0.3,
            ..PpoConfig::default()
        };
        let discrete = matches!(action, PolicyAction::Discrete { .. });
        let mut ppo = Ppo::new(3, action, config, 11);
        ppo.policy.log_std.iter_mut().for_each(|l| *l = -0.3);
        let s = samples(6, 3, action.wire_dim(), discrete);
        let idx: Vec<usize> = (0..6).collect();
        let info = MinibatchInfo {
            size: 6,
            adv_mean: 0.1,
            adv_std: 0.7,
        };
        total_loss(&mut ppo, &s, &idx, info);
        let (ga, gl, gc) = (
            ppo.chunks[0].g_actor.clone(),
            ppo.chunks[0].g_log_std.clone(),
            ppo.chunks[0].g_critic.clone(),
        );
        let h = 1e-2f32;
        let mut checked = 0;
        for which in 0..3 {
            let len = [ga.len(), gl.len(), gc.len()][which];
            for p in (0..len).step_by(3) {
                let orig = *param_mut(&mut ppo, which, p);
                *param_mut(&mut ppo, which, p) = orig + h;
                let lp = total_loss(&mut ppo, &s, &idx, info) as f64;
                *param_mut(&mut ppo, which, p) = orig - h;
                let lm = total_loss(&mut ppo, &s, &idx, info) as f64;
                *param_mut(&mut ppo, which, p) = orig;
                let fd = (lp - lm) / (2.0 * h as f64);
                let g = [&ga, &gl, &gc][which][p] as f64;
                assert!(
                    (fd - g).abs() < 2e-3 + 5e-2 * g.abs(),
                    "{action:?} part {which} param {p}: fd {fd} vs analytic {g}"
                );
                checked += 1;
            }
        }
        assert!(checked > 10);
    }

    #[test]
    fn ppo_loss_gradient_matches_finite_differences_continuous() {
        check_gradients(PolicyAction::Continuous { act_dim: 2 });
    }

    #[test]
    fn ppo_loss_gradient_matches_finite_differences_discrete() {
        check_gradients(PolicyAction::Discrete { n: 3 });
    }

    #[test]
    fn chunked_gradient_equals_single_chunk_gradient() {
        let s = samples(32, 3, 2, false);
        let action = PolicyAction::Continuous { act_dim: 2 };
        let run = |chunk_size| {
            let config = PpoConfig {
                hidden: vec![8],
                minibatch_size: 32,
                chunk_size,
                ..PpoConfig::default()
            };
            let mut ppo = Ppo::new(3, action, config, 2);
            ppo.samples = Samples {
                obs: s.obs.clone(),
                act: s.act.clone(),
                logp: s.logp.clone(),
                adv: s.adv.clone(),
                ret: s.ret.clone(),
                value: s.value.clone(),
            };
            ppo.index = (0..32).collect();
            ppo.minibatch_step(0, 32);
            ppo.g_actor.clone()
        };
        let (one, four) = (run(32), run(8));
        for (a, b) in one.iter().zip(&four) {
            assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()), "{a} vs {b}");
        }
    }
}
