//! [`CarLog`]: the car's MCAP log. `/car/state`, `/car/command`, `/car/policy` carry what the
//! runtime saw and did (and read back as expert observations); beside them Foxglove's
//! well-known schemas draw a picture: `/car/pose` (`foxglove.PoseInFrame`), `/car/scene`
//! (`foxglove.SceneUpdate`: the target path and the driven trace) and `/car/log`
//! (`foxglove.Log`: stops, resumes, policy swaps and rejections).

use std::path::Path;

use llpm_transport::record::{ChannelId, LiveServer, Recorder};
use serde_json::{json, Value};

use crate::error::CarError;

pub use llpm_sim::car::state_log::{OBS_NAMES, STATE_SCHEMA, STATE_TOPIC};
/// The frame every Foxglove message is drawn in: the track's plane, metres.
pub const FRAME: &str = "track";
/// Trace points kept in the scene (the newest); older ones stay in `/car/pose`.
const MAX_TRACE_POINTS: usize = 4000;
/// The scene is rewritten every this many cycles (and at the end).
const SCENE_EVERY: u64 = 10;

/// Fault injection (tests of the car's stops): after this many cycles, every write to the log
/// fails as on a full disk.
pub const FAULT_LOG_FULL_ENV: &str = "LLPM_FAULT_CAR_LOG_FULL_AFTER";

/// Foxglove log levels.
#[derive(Debug, Clone, Copy)]
pub enum Level {
    /// `INFO` (2).
    Info = 2,
    /// `WARNING` (3).
    Warning = 3,
    /// `ERROR` (4).
    Error = 4,
}

/// The car's MCAP file.
pub struct CarLog {
    recorder: Recorder,
    state: ChannelId,
    command: ChannelId,
    policy: ChannelId,
    pose: ChannelId,
    scene: ChannelId,
    log: ChannelId,
    target: Vec<[f64; 2]>,
    trace: Vec<[f64; 2]>,
    cycles: u64,
    /// [`FAULT_LOG_FULL_ENV`]: the cycle count from which writes fail.
    full_after: Option<u64>,
}

impl CarLog {
    /// Creates the log at `path` with the target path `target` (x, y points), its channels
    /// served live on `live` too.
    ///
    /// # Errors
    /// [`CarError::Record`] if the file cannot be made.
    pub fn create(
        path: &Path,
        target: Vec<[f64; 2]>,
        live: Option<&LiveServer>,
    ) -> Result<Self, CarError> {
        let mut recorder = Recorder::create(path, "llpm-car")?;
        if let Some(live) = live {
            recorder.serve_live(live)?;
        }
        let object = |props: Value| json!({"type": "object", "properties": props});
        let num = json!({"type": "number"});
        let vec = json!({"type": "array", "items": {"type": "number"}});
        let state = recorder.channel(
            STATE_TOPIC,
            STATE_SCHEMA,
            &object(json!({
                "cycle": num, "sensor_seq": num, "stamp_ns": num,
                "pose": vec, "features": vec, "obs_names": {"type": "array"},
                "policy_version": num, "stopped": {"type": ["string", "null"]},
                "latency_us": num,
            })),
        )?;
        let command = recorder.channel(
            "/car/command",
            "llpm.car.Command",
            &object(json!({
                "cycle": num, "sensor_seq": num, "accel_mps2": num, "steer_rad": num,
                "action": vec, "stop": {"type": "boolean"},
            })),
        )?;
        let policy = recorder.channel(
            "/car/policy",
            "llpm.car.Policy",
            &object(json!({
                "accepted": {"type": "boolean"}, "version": num, "sha256": {"type": "string"},
                "source": {"type": "string"}, "reason": {"type": "string"},
            })),
        )?;
        let pose = recorder.channel("/car/pose", "foxglove.PoseInFrame", &pose_schema())?;
        let scene = recorder.channel("/car/scene", "foxglove.SceneUpdate", &scene_schema())?;
        let log = recorder.channel("/car/log", "foxglove.Log", &log_schema())?;
        let mut log = Self {
            recorder,
            state,
            command,
            policy,
            pose,
            scene,
            log,
            target,
            trace: Vec::new(),
            cycles: 0,
            full_after: fault_full_after(),
        };
        log.write_scene(llpm_transport::record::now_ns())?;
        Ok(log)
    }

    /// Records one cycle: its state and command (already JSON values) and the pose.
    ///
    /// # Errors
    /// [`CarError::Record`] if writing fails.
    pub fn cycle(
        &mut self,
        time_ns: u64,
        state: &Value,
        command: &Value,
        pose: [f64; 4],
    ) -> Result<(), CarError> {
        self.fault()?;
        self.recorder.write(self.state, time_ns, state)?;
        self.recorder.write(self.command, time_ns, command)?;
        let half = pose[2] / 2.0;
        let pose_msg = json!({
            "timestamp": stamp(time_ns),
            "frame_id": FRAME,
            "pose": {
                "position": {"x": pose[0], "y": pose[1], "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()},
            },
        });
        self.recorder.write(self.pose, time_ns, &pose_msg)?;
        if self.trace.len() == MAX_TRACE_POINTS {
            self.trace.remove(0);
        }
        self.trace.push([pose[0], pose[1]]);
        self.cycles += 1;
        if self.cycles.is_multiple_of(SCENE_EVERY) {
            self.write_scene(time_ns)?;
        }
        Ok(())
    }

    /// Records a policy event.
    ///
    /// # Errors
    /// [`CarError::Record`] if writing fails.
    pub fn policy(&mut self, time_ns: u64, event: &Value) -> Result<(), CarError> {
        self.fault()?;
        self.recorder.write(self.policy, time_ns, event)?;
        Ok(())
    }

    /// Records a line for Foxglove's log panel.
    ///
    /// # Errors
    /// [`CarError::Record`] if writing fails.
    pub fn line(&mut self, time_ns: u64, level: Level, message: &str) -> Result<(), CarError> {
        self.fault()?;
        let msg = json!({
            "timestamp": stamp(time_ns),
            "level": level as u8,
            "message": message,
            "name": "llpm car",
            "file": "",
            "line": 0,
        });
        self.recorder.write(self.log, time_ns, &msg)?;
        Ok(())
    }

    /// Writes the last scene and finishes the file (indexed, fsynced).
    ///
    /// # Errors
    /// [`CarError::Record`] if writing fails.
    pub fn finish(mut self) -> Result<(), CarError> {
        self.write_scene(llpm_transport::record::now_ns())?;
        self.recorder.finish()?;
        Ok(())
    }

    /// The full disk of [`FAULT_LOG_FULL_ENV`], once its cycles are done.
    fn fault(&self) -> Result<(), CarError> {
        match self.full_after {
            Some(n) if self.cycles >= n => Err(CarError::File {
                path: "car log".into(),
                reason: format!(
                    "No space left on device (fault injection: {FAULT_LOG_FULL_ENV}={n})"
                ),
            }),
            _ => Ok(()),
        }
    }

    fn write_scene(&mut self, time_ns: u64) -> Result<(), CarError> {
        let line = |id: &str, points: &[[f64; 2]], rgba: [f64; 4], thickness: f64| {
            json!({
                "timestamp": stamp(time_ns),
                "frame_id": FRAME,
                "id": id,
                "lifetime": {"sec": 0, "nsec": 0},
                "frame_locked": false,
                "metadata": [],
                "arrows": [], "cubes": [], "spheres": [], "cylinders": [],
                "triangles": [], "texts": [], "models": [],
                "lines": [{
                    "type": 0,
                    "pose": {"position": {"x": 0.0, "y": 0.0, "z": 0.0},
                             "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}},
                    "thickness": thickness,
                    "scale_invariant": false,
                    "points": points.iter().map(|p| json!({"x": p[0], "y": p[1], "z": 0.0})).collect::<Vec<_>>(),
                    "color": {"r": rgba[0], "g": rgba[1], "b": rgba[2], "a": rgba[3]},
                    "colors": [],
                    "indices": [],
                }],
            })
        };
        let update = json!({
            "deletions": [],
            "entities": [
                line("target_path", &self.target, [0.6, 0.6, 0.6, 1.0], 0.02),
                line("driven_trace", &self.trace, [0.1, 0.4, 0.9, 1.0], 0.015),
            ],
        });
        self.recorder.write(self.scene, time_ns, &update)?;
        Ok(())
    }
}

/// `{sec, nsec}` of a time in ns since the epoch.
fn stamp(time_ns: u64) -> Value {
    json!({"sec": time_ns / 1_000_000_000, "nsec": time_ns % 1_000_000_000})
}

fn time_schema() -> Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}})
}

fn vector3() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

fn pose3() -> Value {
    json!({"type": "object", "properties": {
        "position": vector3(),
        "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}},
    }})
}

/// Foxglove's `foxglove.PoseInFrame` (JSON Schema, the fields used).
fn pose_schema() -> Value {
    json!({"title": "foxglove.PoseInFrame", "type": "object", "properties": {
        "timestamp": time_schema(), "frame_id": {"type": "string"}, "pose": pose3(),
    }})
}

/// Foxglove's `foxglove.SceneUpdate` with line primitives.
fn scene_schema() -> Value {
    let color = json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let line = json!({"type": "object", "properties": {
        "type": {"type": "integer", "description": "0 LINE_STRIP, 1 LINE_LOOP, 2 LINE_LIST"},
        "pose": pose3(), "thickness": {"type": "number"}, "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": vector3()}, "color": color,
        "colors": {"type": "array", "items": color}, "indices": {"type": "array", "items": {"type": "integer"}},
    }});
    let entity = json!({"type": "object", "properties": {
        "timestamp": time_schema(), "frame_id": {"type": "string"}, "id": {"type": "string"},
        "lifetime": time_schema(), "frame_locked": {"type": "boolean"},
        "metadata": {"type": "array"}, "arrows": {"type": "array"}, "cubes": {"type": "array"},
        "spheres": {"type": "array"}, "cylinders": {"type": "array"},
        "lines": {"type": "array", "items": line}, "triangles": {"type": "array"},
        "texts": {"type": "array"}, "models": {"type": "array"},
    }});
    json!({"title": "foxglove.SceneUpdate", "type": "object", "properties": {
        "deletions": {"type": "array"}, "entities": {"type": "array", "items": entity},
    }})
}

/// Foxglove's `foxglove.Log`.
fn log_schema() -> Value {
    json!({"title": "foxglove.Log", "type": "object", "properties": {
        "timestamp": time_schema(),
        "level": {"type": "integer", "description": "0 UNKNOWN, 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, 5 FATAL"},
        "message": {"type": "string"}, "name": {"type": "string"},
        "file": {"type": "string"}, "line": {"type": "integer", "minimum": 0},
    }})
}

/// The cycle count of [`FAULT_LOG_FULL_ENV`], with a warning, if it is set.
fn fault_full_after() -> Option<u64> {
    if !cfg!(feature = "fault-injection") {
        return None;
    }
    let value = std::env::var(FAULT_LOG_FULL_ENV).ok()?;
    let n = value.parse().ok();
    match n {
        Some(n) => tracing::warn!("fault injection: {FAULT_LOG_FULL_ENV}={n}: the car's log fails as on a full disk after {n} cycles"),
        None => tracing::warn!("fault injection: {FAULT_LOG_FULL_ENV}={value:?} is not a number; ignored"),
    }
    n
}
