//! Expert datasets as llpm reads and writes them (`observations.npz` / `.csv`, see
//! `llpm_proxy::ExpertDataset`): to and from numpy.

use std::path::PathBuf;

use llpm_proxy::{DatasetFormat, ExpertDataset};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use crate::error::{argument, BindingError};

/// Reads an expert dataset (a directory holding `observations.npz` or `.csv`, or such a
/// file) and returns `(observations [N, obs_dim] float32, traj_lengths)`; trajectory `k` is
/// the next `traj_lengths[k]` rows. Raises `OSError` / `ValueError` naming the file.
#[pyfunction]
pub fn read_expert<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<(Bound<'py, PyArray2<f32>>, Vec<usize>)> {
    let data = ExpertDataset::read(&path).map_err(BindingError::from)?;
    let (n, d) = (data.num_states(), data.obs_dim());
    let obs = Array2::from_shape_vec((n, d), data.observations().to_vec())
        .expect("[N][obs_dim]")
        .into_pyarray(py);
    Ok((obs, data.traj_lengths().to_vec()))
}

/// Writes `observations` (`[N, obs_dim]` float32, trajectories back to back) with
/// `traj_lengths` as llpm's expert format at `path` (`.npz` or `.csv`, by extension),
/// atomically. `names` label the CSV columns. Raises `ValueError` for lengths that do not
/// add up, a non-finite value, or no transition at all.
#[pyfunction]
#[pyo3(signature = (path, observations, traj_lengths, names=Vec::new()))]
pub fn write_expert(
    path: PathBuf,
    observations: PyReadonlyArray2<'_, f32>,
    traj_lengths: Vec<usize>,
    names: Vec<String>,
) -> PyResult<()> {
    let d = observations.shape()[1];
    let obs = observations
        .as_slice()
        .map_err(|e| argument(format!("observations: {e}")))?
        .to_vec();
    let format = match path.extension().and_then(|e| e.to_str()) {
        Some("npz") => DatasetFormat::Npz,
        Some("csv") => DatasetFormat::Csv,
        _ => return Err(argument(format!("{path:?}: expected a .npz or .csv file name")).into()),
    };
    let data =
        ExpertDataset::new(obs, d, traj_lengths).map_err(|e| argument(format!("{path:?}: {e}")))?;
    data.write(&path, format, &names)
        .map_err(BindingError::from)?;
    Ok(())
}
