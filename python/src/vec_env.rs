//! [`PyVecEnv`] (`llpm._llpm.RustVecEnv`): `N` envs stepped in Rust in one call, numpy arrays
//! in and out, auto-reset in the same step (the final observation returned beside).

use std::path::PathBuf;

use llpm_sim::{AnyEnv, Env, VecEnv, VecStepOut};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::env_config;
use crate::env::spec_dict;
use crate::error::{argument, BindingError};

/// `(obs [N, d], task_reward [N], terminated [N], truncated [N], final_obs [N, d])`.
type StepArrays<'py> = (
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<f32>>,
);

/// `N` copies of one env; env `i` is reset with `derive_seed(seed, ENV_STREAM, i)`.
#[pyclass(name = "RustVecEnv", module = "llpm._llpm")]
pub struct PyVecEnv {
    venv: VecEnv<AnyEnv>,
    obs: Vec<f32>,
    reward: Vec<f32>,
    terminated: Vec<f32>,
    truncated: Vec<f32>,
    final_obs: Vec<f32>,
    was_reset: bool,
}

#[pymethods]
impl PyVecEnv {
    /// `num_envs` copies of env `name` (shipped config, or the `[env]` table of `config`),
    /// stepped with rayon across the machine's cores when `parallel`.
    #[new]
    #[pyo3(signature = (name=None, num_envs=1, seed=0, config=None, parallel=false))]
    fn new(
        name: Option<&str>,
        num_envs: usize,
        seed: u64,
        config: Option<PathBuf>,
        parallel: bool,
    ) -> PyResult<Self> {
        let config = env_config(name, config.as_deref())?;
        let mut venv = VecEnv::from_config(&config, num_envs, seed).map_err(BindingError::from)?;
        venv.set_parallel(parallel);
        let d = venv.spec().obs_dim();
        Ok(Self {
            venv,
            obs: vec![0.0; num_envs * d],
            reward: vec![0.0; num_envs],
            terminated: vec![0.0; num_envs],
            truncated: vec![0.0; num_envs],
            final_obs: vec![0.0; num_envs * d],
            was_reset: false,
        })
    }

    /// Number of envs `N`.
    #[getter]
    fn num_envs(&self) -> usize {
        self.venv.num_envs()
    }

    /// The envs' spec (see `RustEnv.spec`).
    #[getter]
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, self.venv.spec())
    }

    /// Resets every env and returns the observations `[N, obs_dim]`. With `seed`, env `i` is
    /// reseeded with `derive_seed(seed, ENV_STREAM, i)`; without, a first reset uses the
    /// constructor's seed and later ones continue each env's RNG stream.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        if let Some(seed) = seed {
            self.venv.set_seed(seed);
        }
        if seed.is_some() || !self.was_reset {
            self.venv.reset(&mut self.obs).map_err(BindingError::from)?;
        } else {
            let d = self.venv.spec().obs_dim();
            for (i, row) in self.obs.chunks_mut(d).enumerate() {
                self.venv.env_mut(i).reset(None, row);
            }
        }
        self.was_reset = true;
        Ok(self.matrix(py, self.obs.clone()))
    }

    /// Steps every env with its row of `actions` (`[N, action_dim]` float32; a discrete
    /// action is its index) without the GIL. Returns `(obs, task_reward, terminated,
    /// truncated, final_obs)`: an env whose episode ended is reset at once, `obs` holds its
    /// new first observation and `final_obs` its last one (other rows of `final_obs` are 0).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<StepArrays<'py>> {
        if !self.was_reset {
            return Err(argument("step before reset: call reset() first").into());
        }
        let actions = actions
            .as_slice()
            .map_err(|e| argument(format!("actions: {e}")))?;
        self.final_obs.fill(0.0);
        let Self {
            venv,
            obs,
            reward,
            terminated,
            truncated,
            final_obs,
            ..
        } = self;
        py.detach(|| {
            venv.step(
                actions,
                VecStepOut {
                    obs,
                    task_reward: reward,
                    terminated,
                    truncated,
                    final_obs,
                },
            )
        })
        .map_err(BindingError::from)?;
        let flags = |v: &[f32]| PyArray1::from_iter(py, v.iter().map(|&x| x != 0.0));
        Ok((
            self.matrix(py, self.obs.clone()),
            PyArray1::from_slice(py, &self.reward),
            flags(&self.terminated),
            flags(&self.truncated),
            self.matrix(py, self.final_obs.clone()),
        ))
    }

    /// Env `i`'s full simulator state (float64).
    fn state<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if i >= self.venv.num_envs() {
            return Err(argument(format!("env {i}: only {} envs", self.venv.num_envs())).into());
        }
        let mut out = vec![0.0; self.venv.spec().state_dim()];
        self.venv.env(i).state_into(&mut out);
        Ok(PyArray1::from_vec(py, out))
    }
}

impl PyVecEnv {
    fn matrix<'py>(&self, py: Python<'py>, data: Vec<f32>) -> Bound<'py, PyArray2<f32>> {
        let n = self.venv.num_envs();
        let d = data.len() / n;
        Array2::from_shape_vec((n, d), data)
            .expect("buffers are [N][d]")
            .into_pyarray(py)
    }
}
