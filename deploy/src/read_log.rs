//! [`read_car_log`]: a car's MCAP log read back, its `/car/state` cycles split into the drives
//! the car made, for `--expert car.mcap` (demonstrations driven on the car feed the fit) and
//! for `llpm report car-paths` (the driven trace against the target path).
//!
//! A log is hostile input like any file: its size is bounded before it is read, every message
//! is parsed and checked (shapes, finite values, the observation names), and a log cut off by a
//! crash is read up to its last whole chunk.

use std::path::{Path, PathBuf};

use llpm_sim::car::state_log;
use mcap::read::Options;
use serde::Deserialize;

use crate::error::CarError;
use crate::log::{STATE_SCHEMA, STATE_TOPIC};

pub use llpm_sim::car::state_log::MAX_LOG_BYTES;
/// The largest `/car/state` message.
const MAX_STATE_BYTES: usize = 64 * 1024;

/// One control cycle as the car logged it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedCycle {
    /// The cycle number (0 at the car's start).
    pub cycle: u64,
    /// The pose the reading gave: x, y (m), yaw (rad), v (m/s).
    pub pose: [f64; 4],
    /// The policy's observation `(V_t − v, θ_e, d_e, v)`.
    pub features: [f64; 4],
    /// Why the car was stopped in this cycle, if it was (then no policy drove it).
    pub stopped: Option<String>,
    /// The policy version driving, if any.
    pub policy_version: Option<u64>,
    /// Log time, ns since the UNIX epoch.
    pub time_ns: u64,
    /// The command of this cycle's `/car/command` message, `[accel (m/s²), steer (rad)]`, if
    /// the log has one that gives both.
    pub command: Option<[f64; 2]>,
}

/// A car log's cycles, in the order they were logged.
#[derive(Debug, Clone)]
pub struct CarLogData {
    /// The file.
    pub path: PathBuf,
    /// Every `/car/state` message.
    pub cycles: Vec<LoggedCycle>,
    /// Whether the file ended before its footer (a car killed mid-run); the cycles are those
    /// of its whole chunks.
    pub truncated: bool,
}

/// The schema of `/car/command`.
const COMMAND_SCHEMA: &str = "llpm.car.Command";
/// The topic of the commands.
const COMMAND_TOPIC: &str = "/car/command";

/// The JSON of a `/car/command` message; other fields are ignored (a stop's may have no
/// values).
#[derive(Debug, Deserialize)]
struct CommandMessage {
    cycle: u64,
    accel_mps2: Option<f64>,
    steer_rad: Option<f64>,
}

/// The JSON of a `/car/state` message; other fields are ignored.
#[derive(Debug, Deserialize)]
struct StateMessage {
    cycle: u64,
    pose: [f64; 4],
    features: [f64; 4],
    obs_names: Vec<String>,
    stopped: Option<String>,
    policy_version: Option<u64>,
}

impl CarLogData {
    /// The drives: each a maximal run of consecutive cycles in which a policy drove the car,
    /// followed by the first stopped cycle after it (the state its last command led to).
    /// Drives of fewer than two states are left out; a gap in the cycle numbers (a lost
    /// message) ends a drive.
    pub fn drives(&self) -> Vec<&[LoggedCycle]> {
        state_log::drives(&self.cycles, |c| c.cycle, |c| c.stopped.is_none())
    }
}

/// Reads a car log: every `/car/state` message, checked.
///
/// # Errors
/// [`CarError::File`] naming the file and, for a bad message, its index and field: a file too
/// large, not MCAP, without `/car/state` messages, or with a message that is not a car state
/// of the policy's four observations.
pub fn read_car_log(path: &Path) -> Result<CarLogData, CarError> {
    let fail = |reason: String| CarError::File {
        path: path.to_path_buf(),
        reason,
    };
    let size = std::fs::metadata(path)
        .map_err(|e| fail(format!("cannot read: {e}")))?
        .len();
    state_log::check_log_size(size).map_err(fail)?;
    let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read: {e}")))?;
    let stream = mcap::MessageStream::new_with_options(&bytes, Options::IgnoreEndMagic.into())
        .map_err(|e| fail(format!("not an MCAP file: {e}")))?;
    let mut cycles = Vec::new();
    let mut truncated = false;
    for (index, message) in stream.enumerate() {
        let message = match message {
            Ok(m) => m,
            Err(_) if index > 0 => {
                truncated = true;
                break;
            }
            Err(e) => return Err(fail(format!("not a readable MCAP file: {e}"))),
        };
        if message.channel.topic == COMMAND_TOPIC {
            // The command of the cycle whose state came just before it, when it gives both
            // values, finite; anything else leaves that cycle without one.
            let schema = message.channel.schema.as_ref().map(|s| s.name.as_str());
            if schema != Some(COMMAND_SCHEMA) || message.data.len() > MAX_STATE_BYTES {
                continue;
            }
            if let (Ok(c), Some(last)) = (
                serde_json::from_slice::<CommandMessage>(&message.data),
                cycles.last_mut(),
            ) {
                let last: &mut LoggedCycle = last;
                if let (Some(a), Some(d)) = (c.accel_mps2, c.steer_rad) {
                    if c.cycle == last.cycle && a.is_finite() && d.is_finite() {
                        last.command = Some([a, d]);
                    }
                }
            }
            continue;
        }
        if message.channel.topic != STATE_TOPIC {
            continue;
        }
        let at = |what: String| {
            fail(format!(
                "{STATE_TOPIC} message {} (log time {} ns): {what}",
                cycles.len(),
                message.log_time
            ))
        };
        let schema = message.channel.schema.as_ref().map(|s| s.name.as_str());
        if schema != Some(STATE_SCHEMA) || message.channel.message_encoding != "json" {
            return Err(at(format!(
                "schema {schema:?} in encoding {:?}, expected {STATE_SCHEMA:?} in \"json\"",
                message.channel.message_encoding
            )));
        }
        if message.data.len() > MAX_STATE_BYTES {
            return Err(at(format!(
                "{} bytes, more than {MAX_STATE_BYTES}",
                message.data.len()
            )));
        }
        let state: StateMessage = serde_json::from_slice(&message.data)
            .map_err(|e| at(format!("not a car state: {e}")))?;
        state_log::check_obs_names(&state.obs_names).map_err(at)?;
        for (field, values) in [("pose", &state.pose), ("features", &state.features)] {
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(at(format!("{field} holds {v}, expected finite values")));
            }
        }
        cycles.push(LoggedCycle {
            cycle: state.cycle,
            pose: state.pose,
            features: state.features,
            stopped: state.stopped,
            policy_version: state.policy_version,
            time_ns: message.log_time,
            command: None,
        });
    }
    if cycles.is_empty() {
        return Err(fail(format!(
            "no {STATE_TOPIC} message: not a car log (written by `llpm car`)"
        )));
    }
    Ok(CarLogData {
        path: path.to_path_buf(),
        cycles,
        truncated,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::OBS_NAMES;

    fn cycle(n: u64, stopped: Option<&str>) -> LoggedCycle {
        LoggedCycle {
            cycle: n,
            pose: [n as f64, 0.0, 0.0, 0.3],
            features: [0.0, 0.0, 0.0, 0.3],
            stopped: stopped.map(str::to_owned),
            policy_version: Some(1),
            time_ns: n,
            command: None,
        }
    }

    fn drives_of(cycles: Vec<LoggedCycle>) -> Vec<Vec<u64>> {
        let data = CarLogData {
            path: PathBuf::from("x.mcap"),
            cycles,
            truncated: false,
        };
        data.drives()
            .iter()
            .map(|d| d.iter().map(|c| c.cycle).collect())
            .collect()
    }

    #[test]
    fn drives_end_at_the_first_stopped_cycle_and_at_gaps() {
        let s = Some("estop");
        let cycles = vec![
            cycle(0, Some("no_policy")),
            cycle(1, None),
            cycle(2, None),
            cycle(3, s),
            cycle(4, s),
            cycle(5, None),
            cycle(6, None),
            // cycle 7 lost
            cycle(8, None),
            cycle(9, None),
            cycle(10, None),
            cycle(11, s),
            cycle(12, None), // a single state: no transition
        ];
        assert_eq!(
            drives_of(cycles),
            vec![vec![1, 2, 3], vec![5, 6], vec![8, 9, 10, 11]]
        );
    }

    /// Writes a car log of `states` (each a `/car/state` JSON) and returns its path.
    fn write_log(dir: &Path, states: &[serde_json::Value]) -> PathBuf {
        let path = dir.join("car-1.mcap");
        let mut log =
            crate::log::CarLog::create(&path, vec![[0.0, 0.0], [1.0, 0.0]], None).unwrap();
        for (i, state) in states.iter().enumerate() {
            let command = match i {
                7 => serde_json::json!({"cycle": i, "accel_mps2": 0.25, "steer_rad": -0.1}),
                _ => serde_json::json!({"cycle": i}),
            };
            log.cycle(i as u64 + 1, state, &command, [0.0; 4]).unwrap();
        }
        log.finish().unwrap();
        path
    }

    fn state(n: u64, features: serde_json::Value, names: &[&str]) -> serde_json::Value {
        serde_json::json!({
            "cycle": n, "sensor_seq": n, "stamp_ns": n, "pose": [n as f64, 1.0, 0.5, 0.3],
            "features": features, "obs_names": names, "policy_version": 3,
            "stopped": serde_json::Value::Null, "latency_us": 10.0,
        })
    }

    #[test]
    fn a_written_log_reads_back_cycle_for_cycle() {
        let dir = tempfile::tempdir().unwrap();
        let states: Vec<_> = (0..25)
            .map(|n| {
                state(
                    n,
                    serde_json::json!([0.1, -0.2, n as f64 * 0.01, 0.2]),
                    &OBS_NAMES,
                )
            })
            .collect();
        let data = read_car_log(&write_log(dir.path(), &states)).unwrap();
        assert!(!data.truncated);
        assert_eq!(data.cycles.len(), 25);
        assert_eq!(data.cycles[7].features, [0.1, -0.2, 0.07, 0.2]);
        assert_eq!(data.cycles[7].pose, [7.0, 1.0, 0.5, 0.3]);
        assert_eq!(data.cycles[7].policy_version, Some(3));
        assert_eq!(data.cycles[7].time_ns, 8);
        assert_eq!(data.cycles[7].command, Some([0.25, -0.1]));
        assert_eq!(data.cycles[6].command, None);
        assert_eq!(data.drives().len(), 1);
    }

    #[test]
    fn bad_logs_are_refused_with_the_file_message_and_field() {
        let dir = tempfile::tempdir().unwrap();
        let names = ["a", "b", "c", "d"];
        let path = write_log(
            dir.path(),
            &[state(0, serde_json::json!([0, 0, 0, 0]), &names)],
        );
        let err = read_car_log(&path).unwrap_err().to_string();
        assert!(
            err.contains("car-1.mcap") && err.contains("message 0"),
            "{err}"
        );
        assert!(err.contains("obs_names"), "{err}");

        let short = state(0, serde_json::json!([0, 0, 0]), &OBS_NAMES);
        let err = read_car_log(&write_log(dir.path(), &[short]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("not a car state"), "{err}");

        // json! turns a NaN into null: refused as not a number.
        let nan = state(0, serde_json::json!([0.0, f64::NAN, 0.0, 0.0]), &OBS_NAMES);
        let err = read_car_log(&write_log(dir.path(), &[nan]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("not a car state"), "{err}");

        let err = read_car_log(&write_log(dir.path(), &[]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("no /car/state message"), "{err}");

        let junk = dir.path().join("junk.mcap");
        std::fs::write(&junk, b"not an mcap file at all").unwrap();
        let err = read_car_log(&junk).unwrap_err().to_string();
        assert!(err.contains("junk.mcap") && err.contains("MCAP"), "{err}");
    }

    #[test]
    fn a_log_cut_off_in_its_summary_still_reads_whole() {
        let dir = tempfile::tempdir().unwrap();
        let states: Vec<_> = (0..40)
            .map(|n| state(n, serde_json::json!([0.0, 0.0, 0.0, 0.3]), &OBS_NAMES))
            .collect();
        let path = write_log(dir.path(), &states);
        let bytes = std::fs::read(&path).unwrap();
        // Cut inside the summary section: the data section is whole, the footer gone.
        std::fs::write(&path, &bytes[..bytes.len() - 40]).unwrap();
        let data = read_car_log(&path).unwrap();
        assert_eq!(data.cycles.len(), 40);
    }

    #[test]
    fn a_drive_running_to_the_end_of_the_log_is_kept() {
        assert_eq!(
            drives_of(vec![cycle(4, None), cycle(5, None)]),
            vec![vec![4, 5]]
        );
        assert!(drives_of(vec![cycle(4, Some("estop"))]).is_empty());
    }
}
