//! [`PyEnv`] (`llpm._llpm.RustEnv`): one llpm env, stepped from Python with numpy arrays.

use std::path::PathBuf;

use llpm_sim::render::{Renderer, REFERENCE_SIZE_PX};
use llpm_sim::{
    ActionSpace, AnyEnv, AnyExpert, Env, EnvSpec, Expert, StepInfo, TerminationMeaning,
};
use numpy::{PyArray1, PyArray3, PyArrayMethods, PyReadonlyArray1};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::config::env_config;
use crate::error::argument;

/// One llpm env: `reset(seed)`, `step(action)`, its spec, state and expert; with
/// `render=True` also `render()`, drawn by `llpm_sim::render` (what `llpm eval --video` draws).
#[pyclass(name = "RustEnv", module = "llpm._llpm")]
pub struct PyEnv {
    env: AnyEnv,
    expert: AnyExpert,
    obs: Vec<f32>,
    action: Vec<f32>,
    /// Made only with `render=True`: nothing is drawn or kept otherwise.
    renderer: Option<Renderer>,
}

#[pymethods]
impl PyEnv {
    /// The env `name` (`acrobot`, `car`, ...) with the `[env]` table of its shipped config,
    /// or of the TOML file `config`; `render=True` keeps a renderer of `size` × `size`
    /// pixels (and the car's trace) for `render()`.
    #[new]
    #[pyo3(signature = (name=None, config=None, render=false, size=REFERENCE_SIZE_PX))]
    fn new(
        name: Option<&str>,
        config: Option<PathBuf>,
        render: bool,
        size: usize,
    ) -> PyResult<Self> {
        if render && size == 0 {
            return Err(argument("size: 0 pixels, expected at least 1").into());
        }
        let config = env_config(name, config.as_deref())?;
        let env = AnyEnv::from_config(&config).map_err(crate::error::BindingError::from)?;
        let expert = AnyExpert::for_env(&env);
        let spec = env.spec();
        let (obs, action) = (vec![0.0; spec.obs_dim()], vec![0.0; spec.action_dim()]);
        Ok(Self {
            env,
            expert,
            obs,
            action,
            renderer: render.then(|| Renderer::new(size, size)),
        })
    }

    /// The env's spec as a dict: `name`, `obs_names`, `state_names`, `action_names`,
    /// `discrete_n` (None for a box), `action_low`, `action_high`, `dt_s`,
    /// `max_episode_steps`, `goal_obs`, `termination` (`success` or `failure`).
    #[getter]
    fn spec<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        spec_dict(py, self.env.spec())
    }

    /// Starts an episode (reseeding the env's RNG with `seed` if given) and returns the first
    /// observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f32>> {
        self.env.reset(seed, &mut self.obs);
        if let Some(r) = &mut self.renderer {
            r.reset(&self.env);
        }
        PyArray1::from_slice(py, &self.obs)
    }

    /// Steps with `action` (float32, `action_dim` entries; a discrete action is its index)
    /// and returns `(obs, task_reward, terminated, truncated)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: PyReadonlyArray1<'py, f32>,
    ) -> PyResult<(Bound<'py, PyArray1<f32>>, f32, bool, bool)> {
        let action = action
            .as_slice()
            .map_err(|e| argument(format!("action: {e}")))?;
        let StepInfo {
            task_reward,
            terminated,
            truncated,
        } = self
            .env
            .step(action, &mut self.obs)
            .map_err(crate::error::BindingError::from)?;
        if let Some(r) = &mut self.renderer {
            r.record(&self.env);
        }
        Ok((
            PyArray1::from_slice(py, &self.obs),
            task_reward,
            terminated,
            truncated,
        ))
    }

    /// The current observation (noise-free), without stepping.
    fn observe<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.env.observe_into(&mut self.obs);
        PyArray1::from_slice(py, &self.obs)
    }

    /// The full simulator state (float64, named by `spec["state_names"]`).
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let mut out = vec![0.0; self.env.spec().state_dim()];
        self.env.state_into(&mut out);
        PyArray1::from_vec(py, out)
    }

    /// Restores a state returned by `state()` (the car's trace starts again from it).
    /// Raises `ValueError` for a bad one.
    fn set_state(&mut self, state: PyReadonlyArray1<'_, f64>) -> PyResult<()> {
        let state = state
            .as_slice()
            .map_err(|e| argument(format!("state: {e}")))?;
        self.env
            .set_state(state)
            .map_err(crate::error::BindingError::from)?;
        if let Some(r) = &mut self.renderer {
            r.reset(&self.env);
        }
        Ok(())
    }

    /// The current state drawn as an RGB picture, `[size, size, 3]` uint8. Raises
    /// `ValueError` for an env made without `render=True`.
    fn render<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let Some(r) = &mut self.renderer else {
            return Err(argument("render(): the env was made without render=True").into());
        };
        let canvas = r.render(&self.env);
        let (h, w) = (canvas.height(), canvas.width());
        PyArray1::from_slice(py, canvas.pixels()).reshape([h, w, 3])
    }

    /// The built-in expert's action for the current state.
    fn expert_action<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        self.env.observe_into(&mut self.obs);
        self.expert.act(&self.env, &self.obs, &mut self.action);
        PyArray1::from_slice(py, &self.action)
    }
}

/// An [`EnvSpec`] as a Python dict (see [`PyEnv::spec`]).
pub fn spec_dict<'py>(py: Python<'py>, spec: &EnvSpec) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("name", &spec.name)?;
    d.set_item("obs_names", &spec.obs_names)?;
    d.set_item("state_names", &spec.state_names)?;
    d.set_item("action_names", &spec.action_names)?;
    match &spec.action_space {
        ActionSpace::Discrete { n } => {
            d.set_item("discrete_n", *n)?;
            d.set_item("action_low", Vec::<f32>::new())?;
            d.set_item("action_high", Vec::<f32>::new())?;
        }
        ActionSpace::Continuous { low, high } => {
            d.set_item("discrete_n", py.None())?;
            d.set_item("action_low", low)?;
            d.set_item("action_high", high)?;
        }
    }
    d.set_item("action_dim", spec.action_dim())?;
    d.set_item("dt_s", spec.dt_s)?;
    d.set_item("max_episode_steps", spec.max_episode_steps)?;
    d.set_item("goal_obs", &spec.goal_obs)?;
    let meaning = match spec.termination {
        TerminationMeaning::Success => "success",
        TerminationMeaning::Failure => "failure",
    };
    d.set_item("termination", meaning)?;
    Ok(d)
}
