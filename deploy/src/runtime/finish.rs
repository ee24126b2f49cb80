//! The end of a run: the vehicle left braking, the verifier and the outbox closed, the summary
//! computed and the log closed; and the drop guard, which sends STOP on any other way out
//! (an error returned through `?`, a panic unwinding).

use std::sync::atomic::Ordering;
use std::time::Duration;

use serde_json::json;

use super::{CarRuntime, CarSummary};
use crate::error::CarError;

impl CarRuntime {
    pub(super) fn finish(mut self) -> Result<CarSummary, CarError> {
        // A car that stops its runtime leaves the vehicle braking.
        self.send_stop();
        self.finished = true;
        self.mailbox.closing.store(true, Ordering::Release);
        self.mailbox.raw_ready.notify_all();
        if let Some(handle) = self.verifier.take() {
            let _ = handle.join();
        }
        self.drain_events();
        // Control records that came since the last cycle are judged (and counted) too.
        self.handle_controls(std::time::Instant::now());
        let mut sorted = self.latencies.clone();
        sorted.sort_by(f64::total_cmp);
        let pct = |q: f64| {
            if sorted.is_empty() {
                f64::NAN
            } else {
                sorted[((sorted.len() - 1) as f64 * q).round() as usize]
            }
        };
        self.summary.latency_p50_us = pct(0.5);
        self.summary.latency_p99_us = pct(0.99);
        if self.driven > 0 {
            self.summary.mean_abs_lateral_m = self.sum_abs[0] / self.driven as f64;
            self.summary.mean_abs_heading_rad = self.sum_abs[1] / self.driven as f64;
        }
        self.summary.sensor_rejected = self.vehicle.rejected();
        self.summary.readings_dropped = self.gate.dropped;
        self.publish_status(json!({"event": "exit", "cycles": self.cycle}));
        self.count_outbox();
        self.outbox.close(Duration::from_secs(1));
        let summary = self.summary.clone();
        if let Some(log) = self.log.take() {
            log.finish()?;
        }
        Ok(summary)
    }
}

impl Drop for CarRuntime {
    /// Whatever ends the runtime without [`CarRuntime::run`]'s finish, the vehicle's last
    /// command is STOP.
    fn drop(&mut self) {
        if !self.finished {
            let command = self.stop_command();
            if let Err(err) = self.vehicle.send(&command) {
                tracing::error!(
                    "car {}: the STOP of the drop guard could not be sent: {err}",
                    self.setup.id
                );
            }
        }
        self.mailbox.closing.store(true, Ordering::Release);
        self.mailbox.raw_ready.notify_all();
    }
}
