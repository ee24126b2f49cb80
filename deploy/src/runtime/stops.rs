//! Stops: the operator's e-stop and resume, the latched stop reasons and the stop command.

use std::time::Instant;

use serde_json::json;

use super::CarRuntime;
use crate::error::CarError;
use crate::log::Level;
use crate::safety::StopReason;
use crate::verifier::lock;
use crate::wire::{Command, Control, FLAG_STOP};

impl CarRuntime {
    pub(super) fn handle_controls(&mut self, stale_at: Instant) -> Result<(), CarError> {
        let words: Vec<Control> = lock(&self.mailbox.controls).drain(..).collect();
        for word in words {
            match word {
                Control::EStop => {
                    self.stop(StopReason::EStop, "e-stop")?;
                    self.send_stop()?;
                }
                Control::Resume => {
                    let cause = if Instant::now() >= stale_at {
                        Some(StopReason::SensorStale)
                    } else if self.last_lateral.abs() > self.setup.max_lateral_m {
                        Some(StopReason::LateralBound)
                    } else if self.safety.stopped() == Some(StopReason::PathEnd) {
                        Some(StopReason::PathEnd)
                    } else {
                        None
                    };
                    match self.safety.resume(cause) {
                        Ok(()) => {
                            self.publish_status(
                                json!({"event": "resume", "accepted": true, "cycle": self.cycle}),
                            );
                            self.note(Level::Info, "resumed by the operator");
                        }
                        Err(reason) => {
                            self.publish_status(json!({"event": "resume", "accepted": false, "reason": reason, "cycle": self.cycle}));
                            self.note(Level::Warning, &format!("resume refused: {reason}"));
                        }
                    }
                }
            }
        }
        Ok(())
    }

    /// Latches a stop; on a new one, publishes and logs it. Returns whether it was new.
    pub(super) fn stop(&mut self, reason: StopReason, detail: &str) -> Result<bool, CarError> {
        if !self.safety.stop(reason) {
            return Ok(false);
        }
        self.summary
            .stops
            .push((self.cycle, reason.as_str().to_owned()));
        self.publish_status(json!({
            "event": "stop", "reason": reason.as_str(), "detail": detail, "cycle": self.cycle,
        }));
        let level = if reason == StopReason::PathEnd {
            Level::Info
        } else {
            Level::Warning
        };
        self.note(level, &format!("stop: {reason}: {detail}"));
        Ok(true)
    }

    pub(super) fn stop_reason(&self) -> Option<StopReason> {
        self.safety
            .stopped()
            .or(self.policy.is_none().then_some(StopReason::NoPolicy))
    }

    pub(super) fn stop_command(&self) -> Command {
        Command {
            seq: self.command_seq,
            sensor_seq: self.last_sensor_seq,
            accel_mps2: -self.params.max_accel_mps2,
            steer_rad: 0.0,
            flags: FLAG_STOP,
        }
    }

    pub(super) fn send_stop(&mut self) -> Result<(), CarError> {
        let command = self.stop_command();
        self.vehicle.send(&command)?;
        self.command_seq += 1;
        Ok(())
    }
}
