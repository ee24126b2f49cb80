//! [`Policy`]: an actor network, its action head and the observation normaliser it was
//! trained with; acting on a batch of observations without allocating.

use rand::Rng;

use super::PolicyAction;
use crate::activation::Activation;
use crate::categorical::Categorical;
use crate::gaussian::DiagGaussian;
use crate::init::Init;
use crate::mlp::Mlp;
use crate::running_norm::RunningNorm;
use crate::scratch::MlpScratch;

/// A stochastic policy: `net` maps normalised observations to Gaussian means (with
/// `log_std`) or categorical logits.
///
/// Observations are normalised as `clamp((obs − mean) / sqrt(var + eps), −clip, clip)` with
/// the statistics in `obs_norm`, frozen while the policy acts.
///
/// # File format
/// [`Policy::save`] writes safetensors: the network as `0.weight`, `0.bias`, `2.weight`, …
/// (a PyTorch `nn.Sequential`, see [`TensorFile`]), `log_std` (`[act_dim]`, continuous
/// only), `obs_mean`, `obs_var` (`[obs_dim]`); metadata `llpm.kind = "policy"`,
/// `llpm.action = "continuous:3" | "discrete:3"`, `llpm.obs_clip`, `llpm.obs_eps`,
/// `llpm.env` and any extra entries given. Running it with numpy alone: normalise the
/// observation as above, apply each `x = act(W @ x + b)`, and take the mean (continuous,
/// then clip to [−1, 1]) or the arg-max logit (discrete).
#[derive(Debug, Clone, PartialEq)]
pub struct Policy {
    /// Observations → means or logits.
    pub net: Mlp,
    /// The log-std of a continuous policy (`[act_dim]`); empty for a discrete one.
    pub log_std: Vec<f32>,
    /// The action space.
    pub action: PolicyAction,
    /// Observation statistics used for normalisation.
    pub obs_norm: RunningNorm,
    /// Normalised observations are clamped to `±obs_clip`.
    pub obs_clip: f32,
}

/// Reused buffers for [`Policy::act_into`].
#[derive(Debug, Clone)]
pub struct PolicyScratch {
    normalized: Vec<f32>,
    mlp: MlpScratch,
}

pub(super) const OBS_EPS: f64 = 1e-8;

impl Policy {
    /// A fresh policy: hidden layers with `activation`, orthogonal init (gain √2 for hidden
    /// layers, 0.01 for the output, as the common PPO references do), log-std 0.
    pub fn new<R: Rng + ?Sized>(
        obs_dim: usize,
        action: PolicyAction,
        hidden: &[usize],
        activation: Activation,
        rng: &mut R,
    ) -> Self {
        let mut sizes = vec![obs_dim];
        sizes.extend_from_slice(hidden);
        sizes.push(action.head_dim());
        let mut acts = vec![activation; hidden.len()];
        acts.push(Activation::Identity);
        let mut net = Mlp::new(&sizes, &acts);
        let layers = net.num_layers();
        for l in 0..layers {
            let gain = if l + 1 == layers { 0.01 } else { 2f32.sqrt() };
            net.init_layer(l, Init::Orthogonal { gain }, rng);
        }
        let log_std = match action {
            PolicyAction::Continuous { act_dim } => vec![0.0; act_dim],
            PolicyAction::Discrete { .. } => Vec::new(),
        };
        Self {
            net,
            log_std,
            action,
            obs_norm: RunningNorm::new(obs_dim).with_epsilon(OBS_EPS),
            obs_clip: 10.0,
        }
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.net.input_dim()
    }

    /// Buffers for batches of up to `max_batch` observations.
    pub fn scratch(&self, max_batch: usize) -> PolicyScratch {
        PolicyScratch {
            normalized: vec![0.0; max_batch * self.obs_dim()],
            mlp: self.net.scratch(max_batch),
        }
    }

    /// Normalises a batch of observations into `out` (same shape).
    pub fn normalize_into(&self, obs: &[f32], out: &mut [f32]) {
        self.obs_norm.normalize_into(obs, out, self.obs_clip);
    }

    /// Chooses an action for each observation of `obs` (`[batch][obs_dim]`): sampled with
    /// `rng`, or the mode (mean / arg-max) when `rng` is `None`. Writes actions
    /// (`[batch][wire_dim]`) and their log-probabilities (`[batch]`). No allocation.
    ///
    /// # Panics
    /// If the lengths disagree or the batch exceeds the scratch's.
    pub fn act_into<R: Rng + ?Sized>(
        &self,
        obs: &[f32],
        scratch: &mut PolicyScratch,
        rng: Option<&mut R>,
        actions: &mut [f32],
        log_prob: &mut [f32],
    ) {
        let batch = log_prob.len();
        let x = &mut scratch.normalized[..batch * self.obs_dim()];
        self.normalize_into(obs, x);
        let out = self.net.forward(x, batch, &mut scratch.mlp);
        match self.action {
            PolicyAction::Continuous { act_dim } => {
                let head = DiagGaussian::new(act_dim);
                match rng {
                    Some(rng) => head.sample_into(out, &self.log_std, rng, actions),
                    None => actions.copy_from_slice(out),
                }
                head.log_prob_into(out, &self.log_std, actions, log_prob);
            }
            PolicyAction::Discrete { n } => {
                let head = Categorical::new(n);
                match rng {
                    Some(rng) => head.sample_into(out, rng, actions),
                    None => {
                        for (row, a) in out.chunks_exact(n).zip(actions.iter_mut()) {
                            let best = (0..n).fold(0, |b, k| if row[k] > row[b] { k } else { b });
                            *a = best as f32;
                        }
                    }
                }
                head.log_prob_into(out, actions, log_prob);
            }
        }
    }
}
