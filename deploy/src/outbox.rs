//! [`Outbox`]: the car's status events and telemetry leave the control loop through bounded
//! queues, one per channel, each to a thread of its own that publishes it. The loop never
//! waits for the network: when a queue is full (a subscriber stopped reading and zenoh blocks
//! the put), the message is dropped and counted, and the loop keeps its period and its
//! watchdog. A stalled telemetry link never delays a status event (a stop, the answer to a
//! pushed policy or a control word): the two do not share a queue.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use llpm_transport::net::BytesPublisher;

/// Messages each queue holds before it drops.
pub const OUTBOX_CAPACITY: usize = 256;

/// Fault injection (tests of the loop's timing): the publisher thread sleeps this many
/// milliseconds before each telemetry put, as a put blocked by a stalled subscriber would.
pub const FAULT_STALL_TELEMETRY_ENV: &str = "LLPM_FAULT_STALL_TELEMETRY_MS";

/// Which key a message goes to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// `llpm/car/<id>/status`.
    Status,
    /// `llpm/car/<id>/telemetry`.
    Telemetry,
}

/// The sending side; cheap to clone (the verifier thread has one).
#[derive(Clone)]
pub struct OutboxSender {
    status: SyncSender<Vec<u8>>,
    telemetry: SyncSender<Vec<u8>>,
    dropped: Arc<AtomicU64>,
}

impl OutboxSender {
    /// Queues `message` for `channel`; drops it (counted) when that channel's queue is full.
    pub fn send(&self, channel: Channel, message: Vec<u8>) {
        let tx = match channel {
            Channel::Status => &self.status,
            Channel::Telemetry => &self.telemetry,
        };
        match tx.try_send(message) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Messages dropped so far because a queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The queues and their publisher threads.
pub struct Outbox {
    sender: Option<OutboxSender>,
    threads: Vec<JoinHandle<()>>,
}

impl Outbox {
    /// Starts the threads that publish on `status` and `telemetry`.
    pub fn spawn(status: BytesPublisher, telemetry: BytesPublisher) -> Self {
        let (status_tx, status_rx) = sync_channel(OUTBOX_CAPACITY);
        let (telemetry_tx, telemetry_rx) = sync_channel(OUTBOX_CAPACITY);
        let stall = fault_stall();
        let threads = [
            ("car-status", status, status_rx, Duration::ZERO),
            ("car-telemetry", telemetry, telemetry_rx, stall),
        ]
        .into_iter()
        .filter_map(|(name, publisher, rx, stall)| {
            std::thread::Builder::new()
                .name(name.into())
                .spawn(move || publish_all(&rx, &publisher, stall))
                .ok()
        })
        .collect();
        Self {
            sender: Some(OutboxSender {
                status: status_tx,
                telemetry: telemetry_tx,
                dropped: Arc::new(AtomicU64::new(0)),
            }),
            threads,
        }
    }

    /// A sender onto the queues.
    pub fn sender(&self) -> OutboxSender {
        self.sender
            .clone()
            .expect("the outbox is open until closed")
    }

    /// Closes the queues and waits up to `timeout` for what is queued to be published; a
    /// thread still blocked in a put after that is left to the process's exit.
    pub fn close(&mut self, timeout: Duration) {
        self.sender = None;
        let deadline = Instant::now() + timeout;
        while self.threads.iter().any(|t| !t.is_finished()) && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        for thread in std::mem::take(&mut self.threads) {
            if thread.is_finished() {
                let _ = thread.join();
            }
        }
    }
}

/// Publishes every message of `rx` on `publisher`, each after `stall` (fault injection).
fn publish_all(rx: &Receiver<Vec<u8>>, publisher: &BytesPublisher, stall: Duration) {
    while let Ok(message) = rx.recv() {
        if !stall.is_zero() {
            std::thread::sleep(stall);
        }
        if let Err(err) = publisher.put(&message) {
            tracing::debug!("car outbox: {} not sent: {err}", publisher.key());
        }
    }
}

/// The pause [`FAULT_STALL_TELEMETRY_ENV`] asks for (zero when unset), with a warning.
fn fault_stall() -> Duration {
    if !cfg!(feature = "fault-injection") {
        return Duration::ZERO;
    }
    let Ok(value) = std::env::var(FAULT_STALL_TELEMETRY_ENV) else {
        return Duration::ZERO;
    };
    match value.parse::<u64>() {
        Ok(ms) => {
            tracing::warn!("fault injection: {FAULT_STALL_TELEMETRY_ENV}={ms}: every telemetry put waits {ms} ms");
            Duration::from_millis(ms)
        }
        Err(_) => {
            tracing::warn!("fault injection: {FAULT_STALL_TELEMETRY_ENV}={value:?} is not a number of milliseconds; ignored");
            Duration::ZERO
        }
    }
}
