//! llpm-python: llpm's simulators, vectorised env, proxy rewards, policies and expert data for
//! Python, as the extension module `llpm._llpm` (PyO3, numpy arrays in and out).
//! The Gymnasium classes wrapping it are plain Python in `python/llpm/`.

mod car_log;
mod config;
mod env;
mod error;
mod expert;
mod policy;
mod reward;
mod vec_env;

use pyo3::prelude::*;

/// `derive_seed(seed, stream, index)`: the seed llpm derives for RNG `index` of `stream`
/// (env `i` of a vector env seeded with `seed` is reset with `derive_seed(seed, 1, i)`).
#[pyfunction]
fn derive_seed(seed: u64, stream: u64, index: u64) -> u64 {
    llpm_sim::derive_seed(seed, stream, index)
}

/// The extension module.
#[pymodule]
fn _llpm(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::PyEnv>()?;
    m.add_class::<vec_env::PyVecEnv>()?;
    m.add_class::<reward::PyRewardModel>()?;
    m.add_class::<policy::PyPolicy>()?;
    m.add_function(wrap_pyfunction!(derive_seed, m)?)?;
    m.add_function(wrap_pyfunction!(config::shipped_config, m)?)?;
    m.add_function(wrap_pyfunction!(config::env_names, m)?)?;
    m.add_function(wrap_pyfunction!(expert::read_expert, m)?)?;
    m.add_function(wrap_pyfunction!(expert::write_expert, m)?)?;
    m.add_function(wrap_pyfunction!(car_log::read_car_log, m)?)?;
    m.add("ENV_STREAM", llpm_sim::ENV_STREAM)?;
    Ok(())
}
