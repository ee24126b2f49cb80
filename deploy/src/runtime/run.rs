//! The loop: wait for a reading, an event or a deadline; run a cycle per reading the gate
//! lets through; without readings, the stale-sensor watchdog and the repeated stop.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use llpm_transport::record::now_ns;
use serde_json::json;

use super::{CarRuntime, CarSummary};
use crate::error::CarError;
use crate::safety::StopReason;

impl CarRuntime {
    /// Runs until `interrupt` is set, `max_cycles` are done or (with `exit_at_end`) the path
    /// ends; returns the summary. Nothing the car meets on the way — a failing log, store or
    /// vehicle link, bad input — ends the loop: each latches a stop, and the loop goes on
    /// sending stops with its watchdog. Whatever way it ends, the vehicle's last command is
    /// STOP (also when this is left by a panic: the drop guard sends it).
    ///
    /// # Errors
    /// [`CarError`] if the log cannot be finished at the end (STOP was sent before).
    pub fn run(mut self, interrupt: &AtomicBool) -> Result<CarSummary, CarError> {
        let period = self.setup.period;
        let stale_after = 2 * period;
        let mut seen = self.waker.events();
        let mut last_arrival = Instant::now();
        let mut last_cycle: Option<Instant> = None;
        let mut next_stop_resend = Instant::now() + period;
        self.publish_status(json!({
            "event": "started", "policy_version": self.summary.policy_version,
            "period_s": period.as_secs_f64(),
        }));
        loop {
            if interrupt.load(Ordering::Relaxed)
                || self.setup.max_cycles.is_some_and(|n| self.cycle >= n)
            {
                break;
            }
            let stale_at = last_arrival + stale_after;
            let mut wake = stale_at.min(next_stop_resend);
            if let Some(due) = self.vehicle.next_due() {
                wake = wake.min(due);
            }
            // Wake at least every 100 ms to see an interrupt.
            wake = wake.min(Instant::now() + Duration::from_millis(100));
            seen = self.waker.wait_until(seen, wake);
            self.drain_events();
            self.handle_controls(last_arrival + stale_after);
            let now = Instant::now();
            if let Some(reading) = self.vehicle.poll(now) {
                if let Err(why) = self.gate.admit(&reading, now_ns()) {
                    self.summary.readings_dropped = self.gate.dropped;
                    self.report_rejected(
                        |l| &mut l.readings,
                        json!({"event": "reading", "accepted": false, "reason": format!("{why:?}"), "sensor_seq": reading.sensors.seq}),
                        &format!("sensor reading {} dropped: {why:?}", reading.sensors.seq),
                    );
                    continue;
                }
                if let Some(prev) = last_cycle {
                    if reading.arrived.saturating_duration_since(prev) > period * 3 / 2 {
                        self.summary.reading_gaps += 1;
                    }
                }
                last_cycle = Some(reading.arrived);
                last_arrival = reading.arrived;
                next_stop_resend = reading.arrived + period;
                if self.cycle_once(reading) {
                    break;
                }
                continue;
            }
            // The watchdog arms with the first reading: a car waiting for its sensors at
            // start is not a fault (it sends stops all the same).
            let waiting = last_cycle.is_none();
            if now >= stale_at
                && !waiting
                && !self.safety.causes().any(|c| c == StopReason::SensorStale)
                && self.stop(
                    StopReason::SensorStale,
                    &format!(
                        "no fresh sensor reading for 2 control periods: the last arrived {} µs before",
                        now.saturating_duration_since(last_arrival).as_micros()
                    ),
                )
            {
                next_stop_resend = now;
            }
            if now >= next_stop_resend && (now >= stale_at || waiting) {
                // Without readings the stop is repeated every period, and these ticks are the
                // cycle boundaries where a policy may come in (the car still waits for data).
                self.swap_in();
                self.send_stop();
                next_stop_resend = now + period;
            }
        }
        self.finish()
    }
}
