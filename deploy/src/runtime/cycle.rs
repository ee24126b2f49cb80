//! One cycle for one reading: features, the watchdog's bounds, the policy's action, the
//! command, its latency, telemetry (through the outbox) and the log.

use llpm_transport::record::now_ns;
use serde_json::json;

use super::CarRuntime;
use crate::log::OBS_NAMES;
use crate::outbox::Channel;
use crate::safety::StopReason;
use crate::vehicle::Reading;
use crate::wire::Command;

/// Latencies kept for the percentiles of the summary (the newest).
const LATENCY_WINDOW: usize = 1 << 16;

impl CarRuntime {
    /// One cycle for one reading. Returns whether to exit (the path ended, `exit_at_end`).
    pub(super) fn cycle_once(&mut self, reading: Reading) -> bool {
        self.swap_in();
        let pose = reading.sensors.pose;
        let proj = self.tracker.track(pose[0], pose[1]);
        let features = self.tracker.features(&proj, &pose);
        self.last_lateral = features[2];
        self.last_sensor_seq = reading.sensors.seq;
        if features[2].abs() > self.setup.max_lateral_m {
            self.stop(
                StopReason::LateralBound,
                &format!(
                    "|d_e| = {:.3} m beyond the bound {} m",
                    features[2].abs(),
                    self.setup.max_lateral_m
                ),
            );
        }
        let at_end = self.tracker.at_end(&proj);
        if at_end && !self.summary.reached_end && self.policy.is_some() {
            self.summary.reached_end = true;
            self.summary.periods_to_end = Some(self.driven);
            self.stop(StopReason::PathEnd, "the end of the target path");
        }
        let obs = features.map(|f| f as f32);
        let mut action = [0f32; 2];
        let mut driving = false;
        if let (None, Some((policy, scratch, _))) = (self.safety.stopped(), self.policy.as_mut()) {
            let mut log_prob = [0f32; 1];
            policy.act_into(
                &obs,
                scratch,
                None::<&mut rand_chacha::ChaCha8Rng>,
                &mut action,
                &mut log_prob,
            );
            if action.iter().all(|a| a.is_finite()) {
                driving = true;
            } else {
                self.stop(
                    StopReason::PolicyOutput,
                    &format!("the policy's action {action:?} is not finite"),
                );
            }
        }
        let command = if driving {
            let a = action.map(|a| f64::from(a).clamp(-1.0, 1.0));
            Command {
                seq: self.command_seq,
                sensor_seq: reading.sensors.seq,
                accel_mps2: a[0] * self.params.max_accel_mps2,
                steer_rad: a[1] * self.params.max_steer_rad,
                flags: 0,
            }
        } else {
            self.stop_command()
        };
        self.send(&command);
        let latency = reading.arrived.elapsed();
        let latency_us = latency.as_secs_f64() * 1e6;
        if latency > self.setup.deadline {
            self.summary.late_cycles += 1;
            if self.summary.late_cycles <= 10 || self.summary.late_cycles.is_power_of_two() {
                tracing::warn!(
                    "car {}: cycle {} late: command {latency_us:.0} µs after the reading (deadline {:?}); {} late so far",
                    self.setup.id, self.cycle, self.setup.deadline, self.summary.late_cycles
                );
            }
        }
        if self.latencies.len() == LATENCY_WINDOW {
            self.latencies.remove(0);
        }
        self.latencies.push(latency_us);
        if driving {
            self.driven += 1;
            self.sum_abs[0] += features[2].abs();
            self.sum_abs[1] += features[1].abs();
        }
        let version = self.policy.as_ref().map(|p| p.2);
        let stopped = self.stop_reason().map(StopReason::as_str);
        let causes: Vec<&str> = self.safety.causes().map(StopReason::as_str).collect();
        let time_ns = now_ns();
        let state = json!({
            "cycle": self.cycle, "sensor_seq": reading.sensors.seq, "stamp_ns": reading.sensors.stamp_ns,
            "pose": pose, "features": features,
            "obs_names": OBS_NAMES,
            "policy_version": version, "stopped": stopped, "latency_us": latency_us,
        });
        let command_json = json!({
            "cycle": self.cycle, "sensor_seq": reading.sensors.seq,
            "accel_mps2": command.accel_mps2, "steer_rad": command.steer_rad,
            "action": action, "stop": command.is_stop(),
        });
        let telemetry = json!({
            "car": self.setup.id, "cycle": self.cycle, "sensor_seq": reading.sensors.seq,
            "pose": pose, "features": features, "command": command_json,
            "policy_version": version, "stopped": stopped, "stop_causes": causes,
            "latency_us": latency_us, "late_cycles": self.summary.late_cycles,
        });
        self.out
            .send(Channel::Telemetry, telemetry.to_string().into_bytes());
        let written = self
            .log
            .as_mut()
            .map(|log| log.cycle(time_ns, &state, &command_json, pose));
        if let Some(Err(err)) = written {
            self.log_failed(&err);
        }
        self.cycle += 1;
        self.summary.cycles = self.cycle;
        self.count_outbox();
        at_end && self.setup.exit_at_end && self.summary.reached_end
    }
}
