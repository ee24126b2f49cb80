//! GAIfO: a discriminator `D(s, s') = σ(z(s, s'))` trained to tell expert transitions
//! (label 1) from the learner's (label 0), and the reward `−log(1 − D) = softplus(z)`,
//! optionally normalised by its running statistics on the learner's transitions. The
//! gradient penalty is in `gaifo/penalty.rs`.

use llpm_nn::{
    clip_grad_norm, Activation, Adam, AdamConfig, Init, Mlp, MlpScratch, RunningNorm, StateReader,
    StateWriter, TensorFile, TensorFileError,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod penalty;

pub use penalty::PENALTY_STEP;

use crate::dataset::ExpertDataset;
use crate::error::ProxyError;
use crate::gaifo_config::GaifoConfig;

/// Logits are clamped to `±LOGIT_CLIP`, so the reward lies in `[softplus(−c), softplus(c)]`.
pub const LOGIT_CLIP: f32 = 10.0;

/// Added to the reward's running variance before its square root (`normalize_reward`), as
/// `imitation`'s `RunningNorm` does.
pub const REWARD_NORM_EPSILON: f64 = 1e-5;

fn softplus(z: f32) -> f32 {
    if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

fn sigmoid(z: f32) -> f32 {
    1.0 / (1.0 + (-z).exp())
}

/// The discriminator's inference half: what an actor needs to compute the GAIfO reward.
#[derive(Debug, Clone, PartialEq)]
pub struct GaifoReward {
    net: Mlp,
    mean: Vec<f32>,
    inv_std: Vec<f32>,
    /// `(mean, 1/std)` of the reward when it is normalised: `r = (softplus(z) − mean)/std`.
    reward_norm: Option<(f32, f32)>,
}

/// Reused buffers for [`GaifoReward::rewards_into`].
#[derive(Debug, Clone)]
pub struct GaifoScratch {
    x: Vec<f32>,
    mlp: MlpScratch,
}

impl GaifoReward {
    /// Observation width (the network sees `2 · obs_dim` inputs: `s` and `s'`).
    pub fn obs_dim(&self) -> usize {
        self.mean.len()
    }

    /// The discriminator network (`2 · obs_dim → 1`).
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// Buffers for batches of up to `max_batch` transitions.
    pub fn scratch(&self, max_batch: usize) -> GaifoScratch {
        GaifoScratch {
            x: vec![0.0; max_batch * 2 * self.obs_dim()],
            mlp: self.net.scratch(max_batch),
        }
    }

    /// Writes `[norm(s), norm(s')]` rows for `obs`/`next` into `x`.
    fn inputs_into(&self, obs: &[f32], next: &[f32], x: &mut [f32]) {
        let d = self.obs_dim();
        for ((s, n), row) in obs
            .chunks_exact(d)
            .zip(next.chunks_exact(d))
            .zip(x.chunks_exact_mut(2 * d))
        {
            for i in 0..d {
                row[i] = (s[i] - self.mean[i]) * self.inv_std[i];
                row[d + i] = (n[i] - self.mean[i]) * self.inv_std[i];
            }
        }
    }

    /// Writes the reward `softplus(clamp(z(s, s')))` of each transition into `out`, minus
    /// the running mean and over the running standard deviation when the reward is
    /// normalised. No allocation.
    ///
    /// # Panics
    /// If the lengths disagree or the batch exceeds the scratch's.
    pub fn rewards_into(
        &self,
        obs: &[f32],
        next: &[f32],
        scratch: &mut GaifoScratch,
        out: &mut [f32],
    ) {
        self.raw_rewards_into(obs, next, scratch, out);
        if let Some((mean, inv_std)) = self.reward_norm {
            for r in out.iter_mut() {
                *r = (*r - mean) * inv_std;
            }
        }
    }

    /// [`GaifoReward::rewards_into`] without the normalisation: `softplus(clamp(z))`.
    fn raw_rewards_into(
        &self,
        obs: &[f32],
        next: &[f32],
        scratch: &mut GaifoScratch,
        out: &mut [f32],
    ) {
        self.raw_rewards_with(obs, next, &mut scratch.x, &mut scratch.mlp, out);
    }

    /// [`GaifoReward::raw_rewards_into`] with the buffers apart (`x`: at least
    /// `out.len() · 2 · obs_dim`).
    fn raw_rewards_with(
        &self,
        obs: &[f32],
        next: &[f32],
        x: &mut [f32],
        mlp: &mut MlpScratch,
        out: &mut [f32],
    ) {
        let b = out.len();
        let x = &mut x[..b * 2 * self.obs_dim()];
        self.inputs_into(obs, next, x);
        let z = self.net.forward(x, b, mlp);
        for (r, &z) in out.iter_mut().zip(z) {
            *r = softplus(z.clamp(-LOGIT_CLIP, LOGIT_CLIP));
        }
    }

    /// The reward's range (after the normalisation, if any).
    pub fn bounds(&self) -> (f32, f32) {
        let (lo, hi) = (softplus(-LOGIT_CLIP), softplus(LOGIT_CLIP));
        match self.reward_norm {
            Some((mean, inv_std)) => ((lo - mean) * inv_std, (hi - mean) * inv_std),
            None => (lo, hi),
        }
    }

    /// `(mean, 1/std)` the reward is normalised with, if it is.
    pub fn reward_norm(&self) -> Option<(f32, f32)> {
        self.reward_norm
    }

    /// Stores the discriminator as `d.{2l}.weight`…, `d.obs_mean`, `d.obs_inv_std`, and,
    /// when the reward is normalised, `d.reward_norm` (`[mean, 1/std]`).
    ///
    /// # Errors
    /// [`ProxyError::File`] if a name is taken.
    pub fn write_to(&self, file: &mut TensorFile) -> Result<(), ProxyError> {
        let d = self.obs_dim();
        file.insert_mlp("d.", &self.net)?;
        file.insert("d.obs_mean", vec![d], self.mean.clone())?;
        file.insert("d.obs_inv_std", vec![d], self.inv_std.clone())?;
        if let Some((mean, inv_std)) = self.reward_norm {
            file.insert(REWARD_NORM_TENSOR, vec![2], vec![mean, inv_std])?;
        }
        Ok(())
    }

    /// Reads a discriminator written by [`GaifoReward::write_to`], checking it: a network
    /// of `2·obs_dim → 1` (`obs_dim ≥ 1`) with finite parameters, finite normaliser, and a
    /// finite reward normalisation with `1/std > 0` if there is one (files without
    /// `d.reward_norm`, as all older ones, give the reward unnormalised).
    ///
    /// # Errors
    /// [`ProxyError::File`] for missing, misshapen or non-finite tensors,
    /// [`ProxyError::Metadata`] (`d.mlp`) for a network of another shape.
    pub fn read_from(file: &TensorFile) -> Result<Self, ProxyError> {
        let net = file.finite_mlp("d.")?;
        let inputs = net.input_dim();
        if inputs < 2 || inputs % 2 != 0 || net.output_dim() != 1 {
            return Err(ProxyError::Metadata {
                source_name: file.source_name().to_string(),
                key: "d.mlp".into(),
                reason: format!(
                    "network maps {inputs} → {}, expected 2·obs_dim → 1",
                    net.output_dim()
                ),
            });
        }
        let d = inputs / 2;
        let vec_of = |name: &str| -> Result<Vec<f32>, ProxyError> {
            let values = file.tensor_with_shape(name, &[d])?;
            file.check_finite(name, values)?;
            Ok(values.to_vec())
        };
        let reward_norm = if file.names().any(|n| n == REWARD_NORM_TENSOR) {
            let v = file.tensor_with_shape(REWARD_NORM_TENSOR, &[2])?;
            file.check_finite(REWARD_NORM_TENSOR, v)?;
            if v[1] <= 0.0 {
                return Err(file
                    .value_error(
                        REWARD_NORM_TENSOR,
                        format!("1/std = {}, expected > 0", v[1]),
                    )
                    .into());
            }
            Some((v[0], v[1]))
        } else {
            None
        };
        Ok(Self {
            mean: vec_of("d.obs_mean")?,
            inv_std: vec_of("d.obs_inv_std")?,
            net,
            reward_norm,
        })
    }
}

/// The tensor of a normalised reward's `[mean, 1/std]`.
const REWARD_NORM_TENSOR: &str = "d.reward_norm";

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
    reward: GaifoReward,
    adam: Adam,
    config: GaifoConfig,
    expert_s: Vec<f32>,
    expert_next: Vec<f32>,
    rng: ChaCha8Rng,
    batch_s: Vec<f32>,
    batch_next: Vec<f32>,
    x: Vec<f32>,
    d_z: Vec<f32>,
    grad: Vec<f32>,
    scratch: MlpScratch,
    /// PPO iterations seen by [`Discriminator::iteration`] (for `update_every`).
    iterations: u64,
    /// Running statistics of the raw reward on learner transitions (`normalize_reward`).
    reward_stats: RunningNorm,
    /// Raw rewards of an iteration's learner transitions (`normalize_reward`).
    raw: Vec<f32>,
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

    /// Stores the training state, all but the expert data, under names starting with
    /// `prefix`: tensors `{prefix}params` (the network, layout of [`Mlp::params`]),
    /// `{prefix}obs_mean`, `{prefix}obs_inv_std`, `{prefix}adam.m`, `{prefix}adam.v`, and
    /// metadata `{prefix}obs_dim`, `{prefix}hidden`, `{prefix}adam.t` and `{prefix}rng.seed`
    /// (hex), `{prefix}rng.stream`, `{prefix}rng.word_pos` (the sampler's exact position),
    /// with `update_every > 1`, `{prefix}iterations` (PPO iterations seen) and, with
    /// `normalize_reward`, `{prefix}reward_stats.*` (the reward's running statistics, exact),
    /// written by a [`StateWriter`]; with neither option the state is what it was before
    /// they existed, byte for byte.
    ///
    /// # Errors
    /// [`TensorFileError::Duplicate`] if a name is taken.
    pub fn write_state(&self, file: &mut TensorFile, prefix: &str) -> Result<(), TensorFileError> {
        let mut w = StateWriter::new(file, prefix);
        w.vector("params", self.reward.net.params())?;
        w.vector("obs_mean", &self.reward.mean)?;
        w.vector("obs_inv_std", &self.reward.inv_std)?;
        w.adam("adam", &self.adam)?;
        w.number("obs_dim", self.obs_dim());
        w.text("hidden", &format!("{:?}", self.config.hidden));
        w.rng("rng", &self.rng);
        if self.config.update_every > 1 {
            w.number("iterations", self.iterations);
        }
        if self.config.normalize_reward {
            w.running_norm("reward_stats", &self.reward_stats);
        }
        Ok(())
    }

    /// Restores a training state stored by [`Discriminator::write_state`] under `prefix`,
    /// into a discriminator built with [`Discriminator::new`] on the same expert data and
    /// config: it then updates exactly as the one saved would have. The configuration and
    /// expert data stay this discriminator's; nothing changes on error. A state written
    /// before `update_every` and `normalize_reward` existed (no `{prefix}iterations`, no
    /// `{prefix}reward_stats.*`) restores with 0 iterations seen and empty reward
    /// statistics.
    ///
    /// # Errors
    /// [`TensorFileError::Metadata`] for a missing or malformed entry or a network of other
    /// sizes than this discriminator's (observation width, hidden widths),
    /// [`TensorFileError::MissingTensor`] or [`TensorFileError::Shape`] for a missing or
    /// misshapen tensor; all name the file and the entry.
    pub fn read_state(&mut self, file: &TensorFile, prefix: &str) -> Result<(), TensorFileError> {
        let r = StateReader::new(file, prefix);
        let expect = |name: &str, expected: String| {
            let found = r.text(name)?;
            if found == expected {
                Ok(())
            } else {
                Err(r.error(
                    name,
                    format!("the state is for {found}, this discriminator has {expected}"),
                ))
            }
        };
        expect("obs_dim", self.obs_dim().to_string())?;
        expect("hidden", format!("{:?}", self.config.hidden))?;
        let n = self.reward.net.num_params();
        let d = self.obs_dim();
        let adam = r.adam("adam", &self.adam)?;
        let rng = r.rng("rng")?;
        let params = r.finite_vector("params", n)?;
        let mean = r.finite_vector("obs_mean", d)?.to_vec();
        let inv_std = r.finite_vector("obs_inv_std", d)?.to_vec();
        let present = |name: &str| file.metadata(&r.key(name)).is_some();
        let iterations = if present("iterations") {
            r.number::<u64>("iterations")?
        } else {
            0
        };
        let reward_stats = if self.config.normalize_reward && present("reward_stats.count") {
            r.running_norm("reward_stats", 1)?
        } else {
            RunningNorm::new(1)
        };
        self.reward.net.set_params(params);
        self.reward.mean = mean;
        self.reward.inv_std = inv_std;
        self.adam = adam;
        self.rng = rng;
        self.iterations = iterations;
        self.reward_stats = reward_stats;
        self.refresh_reward_norm();
        Ok(())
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
    fn refresh_reward_norm(&mut self) {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discriminator_learns_to_separate_expert_from_learner_transitions() {
        // Expert contracts towards 0; the "learner" drifts away.
        let mut obs = Vec::new();
        for k in 0..10 {
            let mut s = [1.0 - 0.2 * k as f32, 0.5];
            for _ in 0..20 {
                obs.extend_from_slice(&s);
                s = [0.8 * s[0], 0.8 * s[1]];
            }
        }
        let data = ExpertDataset::new(obs, 2, vec![20; 10]).unwrap();
        let config = GaifoConfig {
            updates_per_iteration: 300,
            batch_size: 64,
            ..GaifoConfig::default()
        };
        let mut disc = Discriminator::new(&data, config, 1);
        let learner_s: Vec<f32> = (0..200).map(|i| (i as f32 * 0.37).sin()).collect();
        let learner_next: Vec<f32> = learner_s.iter().map(|x| x * 1.2 + 0.1).collect();
        let stats = disc.update(&learner_s, &learner_next);
        assert!(stats.loss.is_finite());
        let (es, en) = data.transitions();
        let reward = disc.reward();
        let mut r_e = vec![0.0; es.len() / 2];
        let mut r_l = vec![0.0; 100];
        reward.rewards_into(&es, &en, &mut reward.scratch(200), &mut r_e);
        reward.rewards_into(
            &learner_s,
            &learner_next,
            &mut reward.scratch(200),
            &mut r_l,
        );
        let mean = |v: &[f32]| v.iter().sum::<f32>() / v.len() as f32;
        assert!(
            mean(&r_e) > mean(&r_l) + 1.0,
            "expert {} learner {}",
            mean(&r_e),
            mean(&r_l)
        );
        let (lo, hi) = reward.bounds();
        assert!(r_e.iter().chain(&r_l).all(|&r| r >= lo && r <= hi));
    }

    #[test]
    fn a_restored_state_continues_bit_identically() {
        let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.61).sin()).collect();
        let data = ExpertDataset::new(obs, 2, vec![10, 10, 10]).unwrap();
        let config = GaifoConfig {
            hidden: vec![8],
            updates_per_iteration: 3,
            batch_size: 16,
            ..GaifoConfig::default()
        };
        let learner = |k: usize| -> (Vec<f32>, Vec<f32>) {
            let s: Vec<f32> = (0..40).map(|i| ((i + k) as f32 * 0.37).cos()).collect();
            let n = s.iter().map(|x| x * 1.1 + 0.05).collect();
            (s, n)
        };
        let mut a = Discriminator::new(&data, config.clone(), 3);
        for k in 0..2 {
            let (s, n) = learner(k);
            a.update(&s, &n);
        }
        let mut file = TensorFile::new();
        a.write_state(&mut file, "disc.").unwrap();
        let mut b = Discriminator::new(&data, config.clone(), 99);
        b.read_state(&file, "disc.").unwrap();
        for k in 2..4 {
            let (s, n) = learner(k);
            assert_eq!(a.update(&s, &n), b.update(&s, &n));
        }
        assert_eq!(a.reward(), b.reward());
        assert_eq!(a.adam, b.adam);
        assert_eq!(a.rng, b.rng);

        // Other hidden widths: a named error, and the discriminator is left as it was.
        let mut other = Discriminator::new(
            &data,
            GaifoConfig {
                hidden: vec![9],
                ..config
            },
            1,
        );
        let before = other.reward().clone();
        let err = other.read_state(&file, "disc.").unwrap_err().to_string();
        assert!(err.contains("disc.hidden") && err.contains("[8]"), "{err}");
        assert_eq!(other.reward(), &before);
    }

    /// Two trajectories of 2-D states and a learner whose transitions depend on `k`.
    fn small_data() -> ExpertDataset {
        let obs: Vec<f32> = (0..60).map(|i| (i as f32 * 0.61).sin()).collect();
        ExpertDataset::new(obs, 2, vec![10, 10, 10]).unwrap()
    }

    fn learner_batch(k: usize) -> (Vec<f32>, Vec<f32>) {
        let s: Vec<f32> = (0..600)
            .map(|i| ((i + 7 * k) as f32 * 0.37).cos())
            .collect();
        let n = s.iter().map(|x| x * 1.1 + 0.05 * k as f32).collect();
        (s, n)
    }

    #[test]
    fn update_every_trains_in_the_first_and_every_nth_iteration_only() {
        let config = GaifoConfig {
            hidden: vec![8],
            updates_per_iteration: 2,
            batch_size: 16,
            update_every: 3,
            ..GaifoConfig::default()
        };
        let mut disc = Discriminator::new(&small_data(), config, 3);
        let mut trained = Vec::new();
        for k in 0..7 {
            let before = disc.reward().clone();
            let (s, n) = learner_batch(k);
            let stats = disc.iteration(&s, &n);
            assert_eq!(stats.is_some(), disc.reward() != &before, "iteration {k}");
            trained.push(stats.is_some());
        }
        let want = [true, false, false, true, false, false, true];
        assert_eq!(trained, want);
    }

    #[test]
    fn a_normalised_reward_has_the_running_statistics_of_the_learners_rewards() {
        let config = GaifoConfig {
            hidden: vec![8],
            updates_per_iteration: 20,
            batch_size: 32,
            normalize_reward: true,
            ..GaifoConfig::default()
        };
        let mut disc = Discriminator::new(&small_data(), config, 5);
        assert_eq!(disc.reward().reward_norm(), None);
        let mut raw_all = Vec::new();
        for k in 0..2 {
            let (s, n) = learner_batch(k);
            disc.iteration(&s, &n);
            let reward = disc.reward();
            let (mean, inv_std) = reward.reward_norm().expect("normalised after an iteration");
            let mut r = vec![0.0; s.len() / 2];
            reward.rewards_into(&s, &n, &mut reward.scratch(r.len()), &mut r);
            let (lo, hi) = reward.bounds();
            assert!(r.iter().all(|&x| x >= lo && x <= hi));
            // Undo the normalisation: the raw rewards of this iteration.
            raw_all.extend(r.iter().map(|&x| f64::from(x / inv_std + mean)));
            let m = raw_all.iter().sum::<f64>() / raw_all.len() as f64;
            let var = raw_all.iter().map(|x| (x - m).powi(2)).sum::<f64>() / raw_all.len() as f64;
            assert!(
                (f64::from(mean) - m).abs() < 1e-4,
                "{k}: mean {mean} vs {m}"
            );
            let want = 1.0 / (var + REWARD_NORM_EPSILON).sqrt();
            assert!(
                (f64::from(inv_std) / want - 1.0).abs() < 1e-3,
                "{k}: 1/std {inv_std} vs {want}"
            );
            assert!(var > 1e-4, "rewards too alike to test: var {var}");
        }
        // The reward as stored for the actors keeps its normalisation.
        let mut file = TensorFile::new();
        disc.reward().write_to(&mut file).unwrap();
        assert_eq!(&GaifoReward::read_from(&file).unwrap(), disc.reward());
        let mut bad = TensorFile::new();
        GaifoReward {
            reward_norm: Some((0.5, 0.0)),
            ..disc.reward().clone()
        }
        .write_to(&mut bad)
        .unwrap();
        let err = GaifoReward::read_from(&bad).unwrap_err().to_string();
        assert!(
            err.contains("d.reward_norm") && err.contains("1/std"),
            "{err}"
        );
    }

    #[test]
    fn a_restored_state_with_every_option_continues_bit_identically() {
        let data = small_data();
        let config = GaifoConfig {
            hidden: vec![8],
            updates_per_iteration: 2,
            batch_size: 16,
            update_every: 2,
            grad_penalty: 1.0,
            normalize_reward: true,
            ..GaifoConfig::default()
        };
        let mut a = Discriminator::new(&data, config.clone(), 3);
        for k in 0..3 {
            let (s, n) = learner_batch(k);
            a.iteration(&s, &n);
        }
        let mut file = TensorFile::new();
        a.write_state(&mut file, "disc.").unwrap();
        let mut b = Discriminator::new(&data, config, 99);
        b.read_state(&file, "disc.").unwrap();
        assert_eq!(a.reward(), b.reward());
        for k in 3..6 {
            let (s, n) = learner_batch(k);
            assert_eq!(a.iteration(&s, &n), b.iteration(&s, &n), "iteration {k}");
        }
        assert_eq!(a.reward(), b.reward());
        assert_eq!(a.reward_stats, b.reward_stats);
        assert_eq!(a.iterations, b.iterations);
    }

    #[test]
    fn softplus_is_stable_at_both_ends() {
        assert!((softplus(0.0) - 2f32.ln()).abs() < 1e-6);
        assert!((softplus(50.0) - 50.0).abs() < 1e-4);
        assert!(softplus(-50.0) > 0.0 && softplus(-50.0) < 1e-20);
    }
}
