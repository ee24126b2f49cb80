//! [`PyRewardModel`] (`llpm._llpm.RewardModel`): a reward model file of `llpm fit` or
//! `llpm train` (a proxy landscape and its transform, or a GAIfO discriminator), computing
//! the rewards actors compute.

use std::path::PathBuf;

use llpm_nn::TensorFile;
use llpm_proxy::{RewardModel, RewardScratch, Terminal};
use numpy::{PyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{argument, BindingError};

/// A reward model read from a safetensors file.
#[pyclass(name = "RewardModel", module = "llpm._llpm")]
pub struct PyRewardModel {
    model: RewardModel,
    scratch: RewardScratch,
    capacity: usize,
    obs_dim: usize,
    env: Option<String>,
    kind: &'static str,
}

#[pymethods]
impl PyRewardModel {
    /// Reads `path` (e.g. `proxy.safetensors` of `llpm fit`). Raises `OSError` if it cannot
    /// be read, `ValueError` naming the entry if it is not a usable reward model.
    #[new]
    fn new(path: PathBuf) -> PyResult<Self> {
        let file = TensorFile::open(&path).map_err(BindingError::from)?;
        let model = RewardModel::read_from(&file).map_err(BindingError::from)?;
        let (kind, obs_dim) = match (&model, model.obs_dim()) {
            (RewardModel::Proxy(_), Some(d)) => ("proxy", d),
            (RewardModel::Gaifo(_), Some(d)) => ("gaifo", d),
            _ => {
                return Err(argument(format!(
                    "{path:?}: holds the task reward (reward.kind = task), not a model"
                ))
                .into())
            }
        };
        let capacity = 64;
        Ok(Self {
            scratch: model.scratch(capacity),
            model,
            capacity,
            obs_dim,
            env: file.metadata("llpm.env").map(str::to_string),
            kind,
        })
    }

    /// Observation width the model takes.
    #[getter]
    fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// The env the model was fitted on (metadata `llpm.env`), if recorded.
    #[getter]
    fn env(&self) -> Option<String> {
        self.env.clone()
    }

    /// `proxy` or `gaifo`.
    #[getter]
    fn kind(&self) -> &'static str {
        self.kind
    }

    /// The least and greatest reward the model gives.
    #[getter]
    fn bounds(&self) -> Option<(f32, f32)> {
        self.model.bounds()
    }

    /// The reward of each transition `(obs[b], next_obs[b])` (both `[B, obs_dim]` float32),
    /// as llpm's actors compute it.
    fn rewards<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
        next_obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let b = self.check("obs", &obs)?;
        if self.check("next_obs", &next_obs)? != b {
            return Err(argument(format!(
                "obs has {b} rows, next_obs {}",
                next_obs.shape()[0]
            ))
            .into());
        }
        self.ensure(b);
        let mut out = vec![0.0f32; b];
        let (o, n) = (
            obs.as_slice().expect("checked"),
            next_obs.as_slice().expect("checked"),
        );
        self.model
            .rewards_into(o, n, &[], &mut self.scratch, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// `V(s)` of each row of `obs` (`[B, obs_dim]`), for a proxy model.
    fn values<'py>(
        &mut self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let RewardModel::Proxy(p) = &self.model else {
            return Err(argument("values(): a GAIfO discriminator has no V(s)").into());
        };
        let b = self.check("obs", &obs)?;
        let mut scratch = p.model.scratch(b.max(1));
        let mut out = vec![0.0f32; b];
        p.model
            .values_into(obs.as_slice().expect("checked"), &mut scratch, &mut out);
        Ok(PyArray1::from_vec(py, out))
    }

    /// The value of a terminal state, `r / (1 − γ)` with `r` the model's greatest (goal) or
    /// least (failure) reward, as llpm's learner bootstraps it.
    fn terminal_value(&self, success: bool, gamma: f32) -> f32 {
        let t = if success {
            Terminal::Goal
        } else {
            Terminal::Failure
        };
        self.model.terminal_value(t, gamma)
    }
}

impl PyRewardModel {
    /// Checks a `[B, obs_dim]` contiguous array and returns `B`.
    fn check(&self, name: &str, a: &PyReadonlyArray2<'_, f32>) -> Result<usize, BindingError> {
        let shape = a.shape();
        if shape[1] != self.obs_dim || a.as_slice().is_err() {
            return Err(argument(format!(
                "{name}: shape {shape:?}, expected a contiguous [B, {}] float32 array",
                self.obs_dim
            )));
        }
        Ok(shape[0])
    }

    /// Grows the scratch to batches of `b`.
    fn ensure(&mut self, b: usize) {
        if b > self.capacity {
            self.capacity = b.next_power_of_two();
            self.scratch = self.model.scratch(self.capacity);
        }
    }
}
