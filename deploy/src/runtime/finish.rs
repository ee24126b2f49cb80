//! The end of a run: the vehicle left braking, the verifier joined, the summary computed and
//! the log closed.

use std::sync::atomic::Ordering;

use serde_json::json;

use super::{CarRuntime, CarSummary};
use crate::error::CarError;

impl CarRuntime {
    pub(super) fn finish(mut self) -> Result<CarSummary, CarError> {
        // A car that stops its runtime leaves the vehicle braking.
        let _ = self.send_stop();
        self.mailbox.closing.store(true, Ordering::Release);
        self.mailbox.raw_ready.notify_all();
        if let Some(handle) = self.verifier.take() {
            let _ = handle.join();
        }
        self.drain_events()?;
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
        self.publish_status(json!({"event": "exit", "cycles": self.cycle}));
        if let Some(log) = self.log.take() {
            log.finish()?;
        }
        Ok(self.summary)
    }
}
