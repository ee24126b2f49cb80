//! [`ProxyModel`]: the landscape `V(s)` — an MLP on normalised observations, or a quadratic
//! form — evaluated in batches, saved as safetensors.

use llpm_nn::{Mlp, MlpScratch, TensorFile};

use crate::config::ProxyMethod;
use crate::error::ProxyError;

/// A Lyapunov-like proxy `V(s) = scale · raw(s)`, where `raw` is an MLP on
/// `(s − mean) · inv_std` (fitted methods) or `Σ (w_i (s_i − s*_i))²` (quadratic).
///
/// `scale` is set after fitting so that V is about 1 on the first states of the expert
/// trajectories, which puts expert states where the reward transform is positive, for
/// every method alike.
#[derive(Debug, Clone, PartialEq)]
pub struct ProxyModel {
    pub(crate) method: ProxyMethod,
    pub(crate) goal: Vec<f32>,
    pub(crate) mean: Vec<f32>,
    pub(crate) inv_std: Vec<f32>,
    pub(crate) net: Option<Mlp>,
    pub(crate) quad_weights: Vec<f32>,
    pub(crate) scale: f32,
}

/// Reused buffers for evaluating a [`ProxyModel`] on batches of up to `max_batch` states.
#[derive(Debug, Clone)]
pub struct ProxyScratch {
    pub(crate) normalized: Vec<f32>,
    pub(crate) mlp: Option<MlpScratch>,
    max_batch: usize,
}

impl ProxyModel {
    /// The quadratic proxy `V(s) = scale · Σ (w_i (s_i − s*_i))²`.
    ///
    /// # Panics
    /// If `weights.len() != goal.len()`.
    pub fn quadratic(goal: Vec<f32>, weights: Vec<f32>, scale: f32) -> Self {
        assert_eq!(
            weights.len(),
            goal.len(),
            "one weight per observation entry"
        );
        let dim = goal.len();
        Self {
            method: ProxyMethod::Quadratic,
            goal,
            mean: vec![0.0; dim],
            inv_std: vec![1.0; dim],
            net: None,
            quad_weights: weights,
            scale,
        }
    }

    /// An MLP proxy on normalised inputs.
    ///
    /// # Panics
    /// If the widths disagree: `mean`, `inv_std` and `goal` must have the MLP's input width,
    /// and its output must be 1.
    pub fn mlp(
        method: ProxyMethod,
        goal: Vec<f32>,
        mean: Vec<f32>,
        inv_std: Vec<f32>,
        net: Mlp,
    ) -> Self {
        assert_eq!(net.output_dim(), 1, "V has one output");
        assert_eq!(net.input_dim(), goal.len(), "V input is the observation");
        assert_eq!(mean.len(), goal.len());
        assert_eq!(inv_std.len(), goal.len());
        Self {
            method,
            goal,
            mean,
            inv_std,
            net: Some(net),
            quad_weights: Vec::new(),
            scale: 1.0,
        }
    }

    /// Which method made this model.
    pub fn method(&self) -> ProxyMethod {
        self.method
    }

    /// The equilibrium observation `s*`.
    pub fn goal(&self) -> &[f32] {
        &self.goal
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.goal.len()
    }

    /// The factor applied to the raw landscape.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// Buffers for batches of up to `max_batch` states.
    pub fn scratch(&self, max_batch: usize) -> ProxyScratch {
        ProxyScratch {
            normalized: vec![0.0; max_batch * self.obs_dim()],
            mlp: self.net.as_ref().map(|n| n.scratch(max_batch)),
            max_batch,
        }
    }

    /// Writes `V(s)` for each state of `obs` (`[batch][obs_dim]`, `batch = out.len()`) into
    /// `out`. No allocation.
    ///
    /// # Panics
    /// If `obs.len() != out.len() * obs_dim` or the batch exceeds the scratch's.
    pub fn values_into(&self, obs: &[f32], scratch: &mut ProxyScratch, out: &mut [f32]) {
        let batch = out.len();
        let d = self.obs_dim();
        assert_eq!(obs.len(), batch * d, "obs must be [batch][obs_dim]");
        assert!(batch <= scratch.max_batch, "batch exceeds the scratch");
        match &self.net {
            None => {
                for (s, v) in obs.chunks_exact(d).zip(out.iter_mut()) {
                    let mut sum = 0.0f32;
                    for ((&x, &g), &w) in s.iter().zip(&self.goal).zip(&self.quad_weights) {
                        let e = w * (x - g);
                        sum += e * e;
                    }
                    *v = self.scale * sum;
                }
            }
            Some(net) => {
                let x = &mut scratch.normalized[..batch * d];
                self.normalize_into(obs, x);
                let mlp = scratch.mlp.as_mut().expect("scratch of an MLP proxy");
                let y = net.forward(x, batch, mlp);
                for (v, &raw) in out.iter_mut().zip(y) {
                    *v = self.scale * raw;
                }
            }
        }
    }

    /// `V(s)` of one state (allocates a scratch: not for hot loops).
    pub fn value(&self, obs: &[f32]) -> f32 {
        let mut out = [0.0];
        self.values_into(obs, &mut self.scratch(1), &mut out);
        out[0]
    }

    pub(crate) fn normalize_into(&self, obs: &[f32], out: &mut [f32]) {
        let d = self.obs_dim();
        for (s, x) in obs.chunks_exact(d).zip(out.chunks_exact_mut(d)) {
            for i in 0..d {
                x[i] = (s[i] - self.mean[i]) * self.inv_std[i];
            }
        }
    }

    /// Stores the model in a [`TensorFile`]: tensors `v.{2l}.weight`/`v.{2l}.bias` (MLP),
    /// `v.goal`, `v.obs_mean`, `v.obs_inv_std`, `v.quad_weights`, and metadata
    /// `v.method`, `v.scale`.
    ///
    /// # Errors
    /// [`ProxyError::File`] if a name is already taken in `file`.
    pub fn write_to(&self, file: &mut TensorFile) -> Result<(), ProxyError> {
        let d = self.obs_dim();
        if let Some(net) = &self.net {
            file.insert_mlp("v.", net)?;
        }
        file.insert("v.goal", vec![d], self.goal.clone())?;
        file.insert("v.obs_mean", vec![d], self.mean.clone())?;
        file.insert("v.obs_inv_std", vec![d], self.inv_std.clone())?;
        if self.net.is_none() {
            file.insert("v.quad_weights", vec![d], self.quad_weights.clone())?;
        }
        file.set_metadata("v.method", self.method.name());
        file.set_metadata("v.scale", &format!("{:e}", self.scale));
        Ok(())
    }

    /// Reads a model written by [`ProxyModel::write_to`].
    ///
    /// # Errors
    /// [`ProxyError::File`] for a missing or misshapen tensor, [`ProxyError::Metadata`] for a
    /// missing or unparsable metadata entry; both name the file.
    pub fn read_from(file: &TensorFile) -> Result<Self, ProxyError> {
        let meta = |key: &str| {
            file.metadata(key).ok_or_else(|| ProxyError::Metadata {
                source_name: file.source_name().to_string(),
                key: key.to_string(),
                reason: "missing".to_string(),
            })
        };
        let method_name = meta("v.method")?;
        let method = ProxyMethod::from_name(method_name).ok_or_else(|| ProxyError::Metadata {
            source_name: file.source_name().to_string(),
            key: "v.method".into(),
            reason: format!("`{method_name}` is not llpm, llpm-paper, lyap-risk or quadratic"),
        })?;
        let scale: f32 = meta("v.scale")?.parse().map_err(|_| ProxyError::Metadata {
            source_name: file.source_name().to_string(),
            key: "v.scale".into(),
            reason: "not a number".into(),
        })?;
        let goal = file.tensor("v.goal")?.data.clone();
        let d = goal.len();
        let vec_of = |name: &str| -> Result<Vec<f32>, ProxyError> {
            Ok(file.tensor_with_shape(name, &[d])?.to_vec())
        };
        let mut model = if method == ProxyMethod::Quadratic {
            ProxyModel::quadratic(goal, vec_of("v.quad_weights")?, scale)
        } else {
            let net = file.mlp("v.")?;
            if net.input_dim() != d || net.output_dim() != 1 {
                return Err(ProxyError::Metadata {
                    source_name: file.source_name().to_string(),
                    key: "v.mlp".into(),
                    reason: format!(
                        "network maps {} → {}, expected {d} → 1",
                        net.input_dim(),
                        net.output_dim()
                    ),
                });
            }
            ProxyModel::mlp(
                method,
                goal,
                vec_of("v.obs_mean")?,
                vec_of("v.obs_inv_std")?,
                net,
            )
        };
        model.scale = scale;
        Ok(model)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_nn::{Activation, Init};
    use rand::SeedableRng;

    fn mlp_model() -> ProxyModel {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let net = Mlp::with_init(
            &[3, 8, 1],
            &[Activation::Tanh, Activation::Identity],
            Init::Orthogonal { gain: 1.0 },
            &mut rng,
        );
        let mut m = ProxyModel::mlp(
            ProxyMethod::Llpm,
            vec![0.0, 1.0, 0.0],
            vec![0.5, 0.5, 0.5],
            vec![2.0, 1.0, 0.5],
            net,
        );
        m.scale = 0.75;
        m
    }

    #[test]
    fn quadratic_value_is_weighted_squared_distance_times_scale() {
        let m = ProxyModel::quadratic(vec![1.0, -1.0], vec![2.0, 0.5], 0.1);
        // (2·(3−1))² + (0.5·(1+1))² = 16 + 1
        assert!((m.value(&[3.0, 1.0]) - 1.7).abs() < 1e-6);
        assert_eq!(m.value(&[1.0, -1.0]), 0.0);
    }

    #[test]
    fn batched_values_equal_single_values() {
        let m = mlp_model();
        let obs: Vec<f32> = (0..12).map(|i| (i as f32 * 0.37).sin()).collect();
        let mut out = vec![0.0; 4];
        m.values_into(&obs, &mut m.scratch(8), &mut out);
        for (b, v) in out.iter().enumerate() {
            // Different batch sizes may take different SIMD kernels: equal to rounding.
            let single = m.value(&obs[b * 3..b * 3 + 3]);
            assert!(
                (v - single).abs() <= 1e-6 * (1.0 + single.abs()),
                "{v} vs {single}"
            );
        }
    }

    #[test]
    fn write_then_read_gives_the_same_model() {
        for model in [
            mlp_model(),
            ProxyModel::quadratic(vec![0.0, 2.0], vec![1.0, 3.0], 0.5),
        ] {
            let mut file = TensorFile::new();
            model.write_to(&mut file).unwrap();
            let bytes = file.to_bytes().unwrap();
            let back = TensorFile::from_bytes(&bytes, "test").unwrap();
            assert_eq!(ProxyModel::read_from(&back).unwrap(), model);
        }
    }

    #[test]
    fn a_file_without_a_proxy_is_a_named_error() {
        let mut file = TensorFile::new();
        file.set_metadata("v.method", "llpm");
        file.set_metadata("v.scale", "1");
        let err = ProxyModel::read_from(&file).unwrap_err().to_string();
        assert!(err.contains("v.goal"), "{err}");
        file.set_metadata("v.method", "magic");
        let err = ProxyModel::read_from(&file).unwrap_err().to_string();
        assert!(err.contains("`magic` is not llpm"), "{err}");
    }
}
