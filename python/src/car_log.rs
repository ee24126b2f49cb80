//! Car logs (`.mcap` of `llpm car`) as expert data: the `/car/state` messages split into the
//! drives the car made, as `llpm fit --expert car.mcap` reads them (the rules of
//! [`llpm_sim::car::state_log`], which `llpm_deploy::read_log` follows too; that crate lives
//! behind the transport crate and is not linked here).

use std::path::{Path, PathBuf};

use llpm_sim::car::state_log::{self, STATE_SCHEMA, STATE_TOPIC};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2};
use pyo3::prelude::*;
use serde::Deserialize;

use crate::error::BindingError;

/// The fields of a `/car/state` message the drives need.
#[derive(Debug, Deserialize)]
struct StateMessage {
    cycle: u64,
    features: [f64; 4],
    obs_names: Vec<String>,
    stopped: Option<String>,
}

/// The drives of the car log `path`: each a `[T, 4]` float32 array of the car's
/// observations over a maximal run of consecutive cycles a policy drove, followed by the
/// first stopped cycle after it. Raises `ValueError` naming the file and message at fault.
#[pyfunction]
pub fn read_car_log<'py>(
    py: Python<'py>,
    path: PathBuf,
) -> PyResult<Vec<Bound<'py, PyArray2<f32>>>> {
    let cycles = read_cycles(&path)?;
    let drives = state_log::drives(&cycles, |c| c.cycle, |c| c.stopped.is_none());
    if drives.is_empty() {
        return Err(fail(
            &path,
            format!(
                "{} cycles but no drive of two states or more (every cycle was stopped)",
                cycles.len()
            ),
        )
        .into());
    }
    Ok(drives
        .into_iter()
        .map(|d| {
            let flat: Vec<f32> = d
                .iter()
                .flat_map(|c| c.features.map(|f| f as f32))
                .collect();
            Array2::from_shape_vec((d.len(), 4), flat)
                .expect("[T][4]")
                .into_pyarray(py)
        })
        .collect())
}

fn fail(path: &Path, reason: String) -> BindingError {
    BindingError::Config {
        origin: format!("{}", path.display()),
        reason,
    }
}

fn read_cycles(path: &Path) -> Result<Vec<StateMessage>, BindingError> {
    let io = |source| BindingError::Io {
        path: path.to_path_buf(),
        source,
    };
    let size = std::fs::metadata(path).map_err(io)?.len();
    state_log::check_log_size(size).map_err(|reason| fail(path, reason))?;
    let bytes = std::fs::read(path).map_err(io)?;
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|e| fail(path, format!("not an MCAP file: {e}")))?;
    let mut cycles = Vec::new();
    for (index, message) in stream.enumerate() {
        let message = match message {
            Ok(m) => m,
            Err(_) if index > 0 => break, // cut off by a crash: its whole chunks
            Err(e) => return Err(fail(path, format!("not a readable MCAP file: {e}"))),
        };
        if message.channel.topic != STATE_TOPIC {
            continue;
        }
        let at = |what: String| {
            fail(
                path,
                format!("{STATE_TOPIC} message {}: {what}", cycles.len()),
            )
        };
        let schema = message.channel.schema.as_ref().map(|s| s.name.as_str());
        if schema != Some(STATE_SCHEMA) || message.channel.message_encoding != "json" {
            return Err(at(format!(
                "schema {schema:?}, expected {STATE_SCHEMA:?} in \"json\""
            )));
        }
        let state: StateMessage = serde_json::from_slice(&message.data)
            .map_err(|e| at(format!("not a car state: {e}")))?;
        state_log::check_obs_names(&state.obs_names).map_err(at)?;
        if let Some(v) = state.features.iter().find(|v| !v.is_finite()) {
            return Err(at(format!("features hold {v}, expected finite values")));
        }
        cycles.push(state);
    }
    if cycles.is_empty() {
        return Err(fail(
            path,
            format!("no {STATE_TOPIC} message: not a car log (written by `llpm car`)"),
        ));
    }
    Ok(cycles)
}
