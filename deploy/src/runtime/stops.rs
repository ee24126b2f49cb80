//! Stops: the operator's signed e-stop and resume, the stop causes (every active one kept)
//! and the stop command.

use std::sync::atomic::Ordering;
use std::time::Instant;

use serde_json::json;

use super::CarRuntime;
use crate::control::ControlMsg;
use crate::log::Level;
use crate::safety::StopReason;
use crate::verifier::lock;
use crate::wire::{Command, Control, FLAG_STOP};

impl CarRuntime {
    /// Takes the control records that arrived: each is verified (signature of a trusted key,
    /// this car, a counter above the last one taken) before its word counts.
    pub(super) fn handle_controls(&mut self, stale_at: Instant) {
        let dropped = self.mailbox.controls_dropped.swap(0, Ordering::Relaxed);
        if dropped > 0 {
            self.summary.controls_rejected += dropped;
            self.report_rejected(
                |l| &mut l.controls,
                json!({"event": "control", "accepted": false, "reason": format!("{dropped} control message(s) dropped unread (too long, or too many)")}),
                &format!("{dropped} control message(s) dropped unread"),
            );
        }
        let records: Vec<Vec<u8>> = lock(&self.mailbox.controls).drain(..).collect();
        for bytes in records {
            let last = lock(&self.state).control_counter;
            match ControlMsg::verify(&bytes, self.setup.id, &self.setup.check.trust, last) {
                Ok(msg) => self.apply_control(msg, stale_at),
                Err(rejection) => {
                    self.summary.controls_rejected += 1;
                    let reason = rejection.to_string();
                    self.report_rejected(
                        |l| &mut l.controls,
                        json!({"event": "control", "accepted": false, "reason": reason, "cycle": self.cycle}),
                        &format!("control refused: {reason}"),
                    );
                }
            }
        }
    }

    /// A verified word: its counter is kept (stored before a resume counts), then it acts.
    fn apply_control(&mut self, msg: ControlMsg, stale_at: Instant) {
        let stored = {
            let mut state = lock(&self.state);
            state.control_counter = Some(msg.counter);
            self.setup.store.save_state(&state)
        };
        let word = msg.word.as_str();
        if let Err(err) = stored {
            self.store_failed(&err.to_string());
        }
        let (accepted, reason) = match msg.word {
            Control::EStop => {
                self.stop(StopReason::EStop, "e-stop");
                self.send_stop();
                (true, None)
            }
            // A resume whose counter could not be stored could be replayed: it does nothing.
            Control::Resume => match self.resume(stale_at) {
                Ok(()) => (true, None),
                Err(reason) => (false, Some(reason)),
            },
        };
        self.publish_status(json!({
            "event": "control", "word": word, "counter": msg.counter,
            "accepted": accepted, "reason": reason, "cycle": self.cycle,
        }));
    }

    fn resume(&mut self, stale_at: Instant) -> Result<(), String> {
        let now = Instant::now();
        let (lateral, bound, link_down) = (
            self.last_lateral.abs(),
            self.setup.max_lateral_m,
            self.link_down,
        );
        let result = self.safety.resume(|cause| match cause {
            StopReason::SensorStale => now >= stale_at,
            StopReason::LateralBound => lateral > bound,
            StopReason::VehicleLink => link_down,
            // The path's end stays the end; a car without its log or store does not drive.
            StopReason::PathEnd | StopReason::LogFailed | StopReason::StoreFailed => true,
            StopReason::PolicyOutput | StopReason::EStop | StopReason::NoPolicy => false,
        });
        match &result {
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
        result
    }

    /// Latches a stop cause; on a new one, publishes and logs it. Returns whether it was new.
    pub(super) fn stop(&mut self, reason: StopReason, detail: &str) -> bool {
        self.latch(reason, detail)
    }

    /// [`Self::stop`], for every caller: the faults of the log use it without writing to it.
    pub(super) fn latch(&mut self, reason: StopReason, detail: &str) -> bool {
        if !self.safety.stop(reason) {
            return false;
        }
        self.summary
            .stops
            .push((self.cycle, reason.as_str().to_owned()));
        self.publish_status(json!({
            "event": "stop", "reason": reason.as_str(), "detail": detail, "cycle": self.cycle,
            "causes": self.safety.causes().map(StopReason::as_str).collect::<Vec<_>>(),
        }));
        let level = if reason == StopReason::PathEnd {
            Level::Info
        } else {
            Level::Warning
        };
        self.note(level, &format!("stop: {reason}: {detail}"));
        true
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

    /// Sends one command; a failure latches the vehicle-link stop.
    pub(super) fn send(&mut self, command: &Command) {
        match self.vehicle.send(command) {
            Ok(()) => self.link_down = false,
            Err(err) => self.link_failed(&err),
        }
        self.command_seq += 1;
    }

    pub(super) fn send_stop(&mut self) {
        let command = self.stop_command();
        self.send(&command);
    }

    /// Latches the store failures the verifier met.
    pub(super) fn take_store_failures(&mut self) {
        let failures: Vec<String> = lock(&self.mailbox.store_failures).drain(..).collect();
        for reason in failures {
            self.store_failed(&reason);
        }
    }

    /// Keeps the dropped-message count of the outbox in the summary.
    pub(super) fn count_outbox(&mut self) {
        self.summary.outbox_dropped = self.out.dropped();
    }
}
