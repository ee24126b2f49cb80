//! [`GaifoReward`]: the discriminator's inference half, what an actor needs to compute the
//! GAIfO reward `softplus(clamp(z(s, s')))`, and its file format.

use llpm_nn::{Mlp, MlpScratch, TensorFile};

use crate::error::ProxyError;

/// Logits are clamped to `±LOGIT_CLIP`, so the reward lies in `[softplus(−c), softplus(c)]`.
pub const LOGIT_CLIP: f32 = 10.0;

/// `ln(1 + eˣ)`, without overflow at either end.
pub(super) fn softplus(z: f32) -> f32 {
    if z > 0.0 {
        z + (-z).exp().ln_1p()
    } else {
        z.exp().ln_1p()
    }
}

/// The discriminator's inference half: what an actor needs to compute the GAIfO reward.
#[derive(Debug, Clone, PartialEq)]
pub struct GaifoReward {
    pub(super) net: Mlp,
    pub(super) mean: Vec<f32>,
    pub(super) inv_std: Vec<f32>,
    /// `(mean, 1/std)` of the reward when it is normalised: `r = (softplus(z) − mean)/std`.
    pub(super) reward_norm: Option<(f32, f32)>,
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
    pub(super) fn inputs_into(&self, obs: &[f32], next: &[f32], x: &mut [f32]) {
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
    pub(super) fn raw_rewards_with(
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
