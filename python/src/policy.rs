//! [`PyPolicy`] (`llpm._llpm.Policy`): a policy file of `llpm train`, acting
//! deterministically (mean or arg-max), with its metadata and its parameters for export.

use std::collections::BTreeMap;
use std::path::PathBuf;

use llpm_nn::{Policy, PolicyAction, PolicyScratch};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{argument, BindingError};

/// An llpm policy read from a safetensors file.
#[pyclass(name = "Policy", module = "llpm._llpm")]
pub struct PyPolicy {
    policy: Policy,
    scratch: PolicyScratch,
    capacity: usize,
    metadata: BTreeMap<String, String>,
}

#[pymethods]
impl PyPolicy {
    /// Reads `path`. Raises `OSError` if it cannot be read, `ValueError` naming the entry if
    /// it is not an llpm policy.
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let (policy, file) = Policy::load(&path).map_err(BindingError::from)?;
        let capacity = 64;
        Ok(Self {
            scratch: policy.scratch(capacity),
            policy,
            capacity,
            metadata: file.metadata_map().clone(),
        })
    }

    /// Observation width.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    /// Entries of one action (1 for a discrete policy: the index).
    #[getter]
    fn action_dim(&self) -> usize {
        match self.policy.action {
            PolicyAction::Continuous { act_dim } => act_dim,
            PolicyAction::Discrete { .. } => 1,
        }
    }

    /// The number of discrete actions, or None for a continuous policy.
    #[getter]
    fn discrete_n(&self) -> Option<usize> {
        match self.policy.action {
            PolicyAction::Continuous { .. } => None,
            PolicyAction::Discrete { n } => Some(n),
        }
    }

    /// The file's metadata (`llpm.env`, `llpm.action`, ...).
    #[getter]
    fn metadata(&self) -> BTreeMap<String, String> {
        self.metadata.clone()
    }

    /// The deterministic action of each row of `obs` (`[B, obs_dim]` float32): the Gaussian
    /// mean (unclipped; the env clips to its box) or the arg-max index, `[B, action_dim]`.
    fn act<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let shape = obs.shape();
        let d = self.policy.obs_dim();
        let Ok(x) = obs.as_slice() else {
            return Err(argument("obs: expected a contiguous float32 array").into());
        };
        if shape[1] != d {
            return Err(argument(format!("obs: shape {shape:?}, expected [B, {d}]")).into());
        }
        let b = shape[0];
        if b > self.capacity {
            self.capacity = b.next_power_of_two();
            self.scratch = self.policy.scratch(self.capacity);
        }
        let a = self.action_dim();
        let (mut actions, mut log_prob) = (vec![0.0f32; b * a], vec![0.0f32; b]);
        self.policy
            .act_into::<NoRng>(x, &mut self.scratch, None, &mut actions, &mut log_prob);
        Ok(Array2::from_shape_vec((b, a), actions)
            .expect("[B][a]")
            .into_pyarray(py))
    }

    /// The network's layers: `(weight [out, in], bias [out], activation)` per layer, with
    /// activation one of `tanh`, `relu`, `identity`.
    #[allow(clippy::type_complexity)]
    fn layers<'py>(
        &self,
        py: Python<'py>,
    ) -> Vec<(
        Bound<'py, PyArray2<f32>>,
        Bound<'py, PyArray1<f32>>,
        &'static str,
    )> {
        let net = &self.policy.net;
        (0..net.num_layers())
            .map(|l| {
                let (inp, out) = (net.sizes()[l], net.sizes()[l + 1]);
                let w = net.params()[net.weight_range(l)].to_vec();
                let b = net.params()[net.bias_range(l)].to_vec();
                (
                    Array2::from_shape_vec((out, inp), w)
                        .expect("[out][in]")
                        .into_pyarray(py),
                    PyArray1::from_vec(py, b),
                    net.activations()[l].name(),
                )
            })
            .collect()
    }

    /// The observation normaliser exactly as the policy applies it, in float32:
    /// `(mean, inv_std, clip)` with `x = clip((obs - mean) * inv_std, -clip, clip)`.
    fn normalizer<'py>(
        &self,
        py: Python<'py>,
    ) -> (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<f32>>, f32) {
        let norm = &self.policy.obs_norm;
        let d = norm.dim();
        let mean: Vec<f32> = norm.mean().iter().map(|&m| m as f32).collect();
        let inv_std: Vec<f32> = (0..d)
            .map(|i| (1.0 / (norm.variance(i) + norm.epsilon()).sqrt()) as f32)
            .collect();
        (
            PyArray1::from_vec(py, mean),
            PyArray1::from_vec(py, inv_std),
            self.policy.obs_clip,
        )
    }
}

/// The RNG type named by a deterministic `act_into(.., None, ..)`, which never draws.
type NoRng = rand_chacha::ChaCha8Rng;
