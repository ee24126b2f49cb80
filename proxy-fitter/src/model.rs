//! [`ProxyModel`]: the landscape `V(s)` — an MLP on normalised observations, or a quadratic
//! form — evaluated in batches, saved as safetensors.

use llpm_nn::{Mlp, MlpScratch, TensorFile, MAX_LAYER_WIDTH};

use crate::config::ProxyMethod;
use crate::error::ProxyError;

/// A Lyapunov-like proxy `V(s) = scale · raw(s)`, where `raw` is one of
/// - an MLP with one output on `x = (s − mean) · inv_std` (llpm-paper, lyap-risk);
/// - a sum of squares `‖h(x) − h(x*)‖²/m + prior·‖x − x*‖²/d` of an MLP `h` with `m`
///   outputs (llpm): zero at `s*`, positive elsewhere, and growing away from the expert data
///   at least like the quadratic prior, so that PPO cannot find low V where no expert went;
/// - `Σ (w_i (s_i − s*_i))²` (quadratic).
///
/// `scale` is set after fitting so that the largest V along a typical expert trajectory is
/// 1, which puts expert states where the reward transform is positive, for every method
/// alike.
#[derive(Debug, Clone, PartialEq)]
pub struct ProxyModel {
    pub(crate) method: ProxyMethod,
    pub(crate) goal: Vec<f32>,
    pub(crate) mean: Vec<f32>,
    pub(crate) inv_std: Vec<f32>,
    pub(crate) net: Option<Mlp>,
    pub(crate) quad_weights: Vec<f32>,
    pub(crate) scale: f32,
    /// The sum-of-squares form, when `net` has more than one output.
    pub(crate) sos: Option<SosHead>,
}

/// The sum-of-squares form's constants.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SosHead {
    /// Weight of the quadratic prior `‖x − x*‖²/d`.
    pub prior: f32,
    /// `h(x*)`, refreshed whenever the network changes.
    pub h_goal: Vec<f32>,
}

/// Reused buffers for evaluating a [`ProxyModel`] on batches of up to `max_batch` states.
#[derive(Debug, Clone)]
pub struct ProxyScratch {
    pub(crate) normalized: Vec<f32>,
    pub(crate) goal_normalized: Vec<f32>,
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
            sos: None,
        }
    }

    /// An MLP proxy on normalised inputs: scalar when the network has one output, else the
    /// sum-of-squares form with quadratic prior weight `prior`.
    ///
    /// # Panics
    /// If the widths disagree: `mean`, `inv_std` and `goal` must have the MLP's input width.
    pub fn mlp(
        method: ProxyMethod,
        goal: Vec<f32>,
        mean: Vec<f32>,
        inv_std: Vec<f32>,
        net: Mlp,
        prior: f32,
    ) -> Self {
        assert_eq!(net.input_dim(), goal.len(), "V input is the observation");
        assert_eq!(mean.len(), goal.len());
        assert_eq!(inv_std.len(), goal.len());
        let sos = (net.output_dim() > 1).then(|| SosHead {
            prior,
            h_goal: vec![0.0; net.output_dim()],
        });
        let mut model = Self {
            method,
            goal,
            mean,
            inv_std,
            net: Some(net),
            quad_weights: Vec::new(),
            scale: 1.0,
            sos,
        };
        model.refresh_goal();
        model
    }

    /// Recomputes `h(x*)` of the sum-of-squares form after the network changed.
    pub(crate) fn refresh_goal(&mut self) {
        let (Some(net), Some(_)) = (&self.net, &self.sos) else {
            return;
        };
        let mut x = vec![0.0; self.obs_dim()];
        self.normalize_into(&self.goal, &mut x);
        let h = net.forward(&x, 1, &mut net.scratch(1)).to_vec();
        self.sos.as_mut().expect("checked above").h_goal = h;
    }

    fn sos_value(sos: &SosHead, h: &[f32], x: &[f32], x_goal: &[f32]) -> f32 {
        sos_raw(h, &sos.h_goal, x, x_goal, sos.prior)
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
            goal_normalized: vec![0.0; self.obs_dim()],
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
                match &self.sos {
                    None => {
                        for (v, &raw) in out.iter_mut().zip(y) {
                            *v = self.scale * raw;
                        }
                    }
                    Some(sos) => {
                        let m = net.output_dim();
                        let x_goal = &mut scratch.goal_normalized;
                        self.normalize_into(&self.goal, x_goal);
                        for (b, v) in out.iter_mut().enumerate() {
                            let raw = Self::sos_value(
                                sos,
                                &y[b * m..(b + 1) * m],
                                &x[b * d..(b + 1) * d],
                                x_goal,
                            );
                            *v = self.scale * raw;
                        }
                    }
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
        if let Some(sos) = &self.sos {
            file.set_metadata("v.sos_prior", &format!("{:e}", sos.prior));
        }
        file.set_metadata("v.scale", &format!("{:e}", self.scale));
        Ok(())
    }

    /// Reads a model written by [`ProxyModel::write_to`], checking every entry, so that the
    /// model returned evaluates any batch of observations without a panic.
    ///
    /// # Errors
    /// [`ProxyError::File`] for a missing, misshapen or non-finite tensor (a goal of 1 to
    /// [`MAX_LAYER_WIDTH`] entries, finite normaliser, weights and network parameters),
    /// [`ProxyError::Metadata`] for a missing or unparsable metadata entry, a scale that is
    /// not finite and positive, a prior that is not finite and ≥ 0, or a network that does
    /// not fit the goal; both name the file.
    pub fn read_from(file: &TensorFile) -> Result<Self, ProxyError> {
        let meta_err = |key: &str, reason: String| ProxyError::Metadata {
            source_name: file.source_name().to_string(),
            key: key.to_string(),
            reason,
        };
        let meta = |key: &str| {
            file.metadata(key)
                .ok_or_else(|| meta_err(key, "missing".into()))
        };
        let method_name = meta("v.method")?;
        let method = ProxyMethod::from_name(method_name).ok_or_else(|| {
            meta_err(
                "v.method",
                format!("`{method_name}` is not llpm, llpm-paper, lyap-risk or quadratic"),
            )
        })?;
        let number = |key: &str, text: &str, positive: bool| -> Result<f32, ProxyError> {
            let x: f32 = text
                .parse()
                .map_err(|_| meta_err(key, "not a number".into()))?;
            let ok = x.is_finite() && (x > 0.0 || (!positive && x == 0.0));
            if !ok {
                let expected = if positive { "> 0" } else { "≥ 0" };
                return Err(meta_err(
                    key,
                    format!("{x}, expected a finite value {expected}"),
                ));
            }
            Ok(x)
        };
        let scale = number("v.scale", meta("v.scale")?, true)?;
        let goal = file.tensor("v.goal")?;
        let d = goal.data.len();
        if goal.shape != [d] || d == 0 || d > MAX_LAYER_WIDTH {
            return Err(ProxyError::File(file.value_error(
                "v.goal",
                format!(
                    "shape {:?}, expected [d] with d in 1..={MAX_LAYER_WIDTH}",
                    goal.shape
                ),
            )));
        }
        let vec_of = |name: &str| -> Result<Vec<f32>, ProxyError> {
            let values = file.tensor_with_shape(name, &[d])?;
            file.check_finite(name, values)?;
            Ok(values.to_vec())
        };
        let goal = vec_of("v.goal")?;
        let mut model = if method == ProxyMethod::Quadratic {
            ProxyModel::quadratic(goal, vec_of("v.quad_weights")?, scale)
        } else {
            let net = file.finite_mlp("v.")?;
            let prior = match file.metadata("v.sos_prior") {
                None => 0.0,
                Some(text) => number("v.sos_prior", text, false)?,
            };
            let sos = file.metadata("v.sos_prior").is_some();
            if net.input_dim() != d || (net.output_dim() == 1) == sos {
                return Err(meta_err(
                    "v.mlp",
                    format!(
                        "network maps {} → {}, expected {d} → 1 (scalar) or {d} → m > 1 (with v.sos_prior)",
                        net.input_dim(),
                        net.output_dim()
                    ),
                ));
            }
            ProxyModel::mlp(
                method,
                goal,
                vec_of("v.obs_mean")?,
                vec_of("v.obs_inv_std")?,
                net,
                prior,
            )
        };
        model.scale = scale;
        Ok(model)
    }
}

/// `‖h − h*‖²/m + prior·‖x − x*‖²/d`: the sum-of-squares landscape of one normalised input
/// `x` whose network output is `h`.
pub(crate) fn sos_raw(h: &[f32], h_goal: &[f32], x: &[f32], x_goal: &[f32], prior: f32) -> f32 {
    let m = h.len() as f32;
    let d = x.len() as f32;
    let learned: f32 = h.iter().zip(h_goal).map(|(a, b)| (a - b) * (a - b)).sum();
    let quad: f32 = x.iter().zip(x_goal).map(|(a, b)| (a - b) * (a - b)).sum();
    learned / m + prior * quad / d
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
            0.0,
        );
        m.scale = 0.75;
        m
    }

    fn sos_model() -> ProxyModel {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let net = Mlp::with_init(
            &[3, 8, 4],
            &[Activation::Tanh, Activation::Identity],
            Init::Orthogonal { gain: 1.0 },
            &mut rng,
        );
        ProxyModel::mlp(
            ProxyMethod::Llpm,
            vec![0.5, 1.0, 0.0],
            vec![0.5, 0.5, 0.5],
            vec![2.0, 1.0, 0.5],
            net,
            0.1,
        )
    }

    #[test]
    fn sum_of_squares_form_is_zero_at_the_goal_and_positive_elsewhere() {
        let m = sos_model();
        assert!(m.value(&[0.5, 1.0, 0.0]).abs() < 1e-6);
        for i in 0..20 {
            let s = [(i as f32 * 0.3).sin(), (i as f32).cos(), i as f32 * 0.1];
            assert!(m.value(&s) > 0.0);
        }
        // Far from the data the quadratic prior dominates: V grows without bound.
        assert!(m.value(&[50.0, 1.0, 0.0]) > 10.0 * m.value(&[5.0, 1.0, 0.0]));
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
            sos_model(),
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
