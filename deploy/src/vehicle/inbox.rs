//! [`Inbox`]: what a network vehicle's subscriber callback shares with the control loop — the
//! newest decoded reading not yet taken, and the count of messages that did not decode.

use std::fmt::Display;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use super::{Reading, Waker};
use crate::wire::SensorReading;

/// The newest reading and the rejected count of one sensor subscription.
#[derive(Default)]
pub(super) struct Inbox {
    pub(super) newest: Mutex<Option<Reading>>,
    pub(super) rejected: AtomicU64,
}

impl Inbox {
    /// Takes one decoded message that arrived at `arrived`: a reading newer than the one
    /// waiting replaces it (an older one never does; the runtime's gate then judges the one it
    /// takes: seq, stamp, period) and wakes `waker`; a message that did not decode is counted
    /// and reported as `dropped` says (the first ten, then at powers of two).
    pub(super) fn offer<E: Display>(
        &self,
        decoded: Result<SensorReading, E>,
        arrived: Instant,
        waker: &Waker,
        dropped: &str,
    ) {
        match decoded {
            Ok(sensors) => {
                let mut newest = self.newest.lock().unwrap_or_else(|e| e.into_inner());
                if newest.is_none_or(|n| sensors.seq > n.sensors.seq) {
                    *newest = Some(Reading { sensors, arrived });
                }
                drop(newest);
                waker.notify();
            }
            Err(err) => {
                let n = self.rejected.fetch_add(1, Ordering::Relaxed);
                if n < 10 || n.is_power_of_two() {
                    tracing::warn!("{dropped}: {err} ({} so far)", n + 1);
                }
            }
        }
    }
}
