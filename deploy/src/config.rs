//! `[car]`: the car runtime's table of a car config (beside `[env]`, which describes the car
//! and its target path).

use std::path::PathBuf;

use llpm_transport::net::ZenohConfig;
use serde::{Deserialize, Serialize};

use crate::vehicle::{Ros2VehicleConfig, SimVehicleConfig};

/// Which vehicle the runtime drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Backend {
    /// The car model with the hardware parameters, paced by the wall clock.
    #[default]
    Sim,
    /// A bridge on the network: sensors and commands as Zenoh topics.
    Zenoh,
    /// A ROS 2 robot on rmw_zenoh: odometry in, drive commands out (`[car.ros2]`).
    Ros2,
}

/// The `[car]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CarRuntimeConfig {
    /// `sim`, `zenoh` or `ros2`.
    pub backend: Backend,
    /// Wall-clock control period (s); default the env's `Δt`. The simulated car integrates
    /// `Δt` per period whatever this is, so a shorter period runs faster than real time.
    pub period_s: Option<f64>,
    /// Budget from a reading's arrival to its command (s); a cycle over it is late. Default a
    /// tenth of the period.
    pub deadline_s: Option<f64>,
    /// The watchdog stops the car when `|d_e|` exceeds this (m); default the env's track
    /// half-width.
    pub max_lateral_m: Option<f64>,
    /// A reading whose `stamp_ns` is further than this from the car's clock (s) is dropped;
    /// default one control period. The bridge stamps readings with its UNIX time, so run it on
    /// the car computer or keep the clocks in step (chrony, PTP) well within this.
    pub max_reading_age_s: Option<f64>,
    /// Public keys whose signatures the car accepts: files (`KEY.pub` of `llpm keygen`) or
    /// 64 hex digits. Relative paths are from the config file's directory.
    pub trust_keys: Vec<String>,
    /// The car's state directory: the last accepted policy and what the car accepted over its
    /// life (the highest policy version, the rollbacks and control counters taken), which
    /// keeps replays out. No default: a car must not lose it to another working directory.
    /// Relative paths are from the config file's directory.
    pub state_dir: Option<PathBuf>,
    /// Where the MCAP logs go (relative: to the working directory).
    pub log_dir: PathBuf,
    /// Serve the log's channels live over Foxglove's WebSocket protocol on this `HOST:PORT`
    /// (e.g. "127.0.0.1:8765"; Foxglove: Open connection → Foxglove WebSocket →
    /// ws://HOST:PORT). Unauthenticated: bind it to a trusted network only.
    pub foxglove: Option<String>,
    /// The simulated vehicle.
    pub sim: SimVehicleConfig,
    /// The ROS 2 robot of the `ros2` backend: its topics, QoS and Zenoh router.
    pub ros2: Ros2VehicleConfig,
    /// The car's Zenoh session (policy, status, telemetry, control; and the vehicle for the
    /// `zenoh` backend).
    pub zenoh: ZenohConfig,
}

impl Default for CarRuntimeConfig {
    fn default() -> Self {
        Self {
            backend: Backend::Sim,
            period_s: None,
            deadline_s: None,
            max_lateral_m: None,
            max_reading_age_s: None,
            trust_keys: Vec::new(),
            state_dir: None,
            log_dir: PathBuf::from("car-logs"),
            foxglove: None,
            sim: SimVehicleConfig::default(),
            ros2: Ros2VehicleConfig::default(),
            zenoh: ZenohConfig::default(),
        }
    }
}
