//! What the car says: status messages on its status key (through the outbox: never blocking
//! the loop), lines to stderr and the log; the faults of the car's own outputs (the log, the
//! store, the vehicle link), each of which latches a stop; reports of rejected input, limited
//! to a few per window.

use std::time::Instant;

use llpm_transport::record::now_ns;
use serde_json::{json, Value};

use super::CarRuntime;
use crate::error::CarError;
use crate::log::Level;
use crate::outbox::Channel;
use crate::rate::{RateLimit, Verdict};
use crate::safety::StopReason;

impl CarRuntime {
    pub(super) fn publish_status(&self, mut event: Value) {
        event["car"] = json!(self.setup.id);
        self.out
            .send(Channel::Status, event.to_string().into_bytes());
    }

    /// Logs a line to stderr and to the MCAP log.
    pub(super) fn note(&mut self, level: Level, message: &str) {
        let id = self.setup.id;
        match level {
            Level::Info => tracing::info!("car {id}: {message}"),
            Level::Warning => tracing::warn!("car {id}: {message}"),
            Level::Error => tracing::error!("car {id}: {message}"),
        }
        let written = self
            .log
            .as_mut()
            .map(|log| log.line(now_ns(), level, message));
        if let Some(Err(err)) = written {
            self.log_failed(&err);
        }
    }

    /// Reports one rejected input of the kind `pick` counts: a status event and a warning,
    /// unless the limiter suppresses it (the next report says how many were). Returns whether
    /// it was reported.
    pub(super) fn report_rejected(
        &mut self,
        pick: fn(&mut super::Limits) -> &mut RateLimit,
        mut event: Value,
        message: &str,
    ) -> bool {
        let Verdict::Report { suppressed } = pick(&mut self.limits).judge(Instant::now()) else {
            return false;
        };
        let message = if suppressed > 0 {
            event["suppressed_before"] = json!(suppressed);
            format!("{message} ({suppressed} more like it not reported)")
        } else {
            message.to_owned()
        };
        self.publish_status(event);
        self.note(Level::Warning, &message);
        true
    }

    /// The log could not be written: it is closed, and the car stops (it does not drive
    /// unlogged). The loop goes on sending stops.
    pub(super) fn log_failed(&mut self, err: &CarError) {
        self.log = None;
        let detail = format!("the car's log failed: {err}");
        tracing::error!("car {}: {detail}", self.setup.id);
        self.latch(StopReason::LogFailed, &detail);
    }

    /// The policy or the car's state could not be stored: the car stops.
    pub(super) fn store_failed(&mut self, reason: &str) {
        self.latch(
            StopReason::StoreFailed,
            &format!("the car's state could not be stored: {reason}"),
        );
    }

    /// A command could not be sent: the car stops (the bridge's dead-man rule stops the
    /// vehicle when no command comes) and keeps trying to send stops.
    pub(super) fn link_failed(&mut self, err: &CarError) {
        self.link_down = true;
        let detail = format!("a command could not be sent: {err}");
        if !self.latch(StopReason::VehicleLink, &detail) {
            self.report_rejected(
                |l| &mut l.faults,
                json!({"event": "fault", "reason": "vehicle_link", "detail": detail}),
                &detail,
            );
        }
    }
}
