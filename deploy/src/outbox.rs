//! [`Outbox`]: the car's status events and telemetry leave the control loop through a bounded
//! queue to a thread of their own, which publishes them. The loop never waits for the
//! network: when the queue is full (a subscriber stopped reading and zenoh blocks the put),
//! the message is dropped and counted, and the loop keeps its period and its watchdog.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use llpm_transport::net::BytesPublisher;

/// Messages the queue holds before it drops.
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
    tx: SyncSender<(Channel, Vec<u8>)>,
    dropped: Arc<AtomicU64>,
}

impl OutboxSender {
    /// Queues `message` for `channel`; drops it (counted) when the queue is full.
    pub fn send(&self, channel: Channel, message: Vec<u8>) {
        match self.tx.try_send((channel, message)) {
            Ok(()) => {}
            Err(TrySendError::Full(_) | TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
            }
        }
    }

    /// Messages dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// The queue and its publisher thread.
pub struct Outbox {
    sender: Option<OutboxSender>,
    thread: Option<JoinHandle<()>>,
}

impl Outbox {
    /// Starts the thread that publishes on `status` and `telemetry`.
    pub fn spawn(status: BytesPublisher, telemetry: BytesPublisher) -> Self {
        let (tx, rx) = sync_channel(OUTBOX_CAPACITY);
        let stall = fault_stall();
        let thread = std::thread::Builder::new()
            .name("car-outbox".into())
            .spawn(move || publish_all(&rx, &status, &telemetry, stall))
            .ok();
        Self {
            sender: Some(OutboxSender {
                tx,
                dropped: Arc::new(AtomicU64::new(0)),
            }),
            thread,
        }
    }

    /// A sender onto the queue.
    pub fn sender(&self) -> OutboxSender {
        self.sender
            .clone()
            .expect("the outbox is open until closed")
    }

    /// Closes the queue and waits up to `timeout` for what is queued to be published; a
    /// thread still blocked in a put after that is left to the process's exit.
    pub fn close(&mut self, timeout: Duration) {
        self.sender = None;
        let Some(thread) = self.thread.take() else {
            return;
        };
        let deadline = Instant::now() + timeout;
        while !thread.is_finished() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(5));
        }
        if thread.is_finished() {
            let _ = thread.join();
        }
    }
}

fn publish_all(
    rx: &Receiver<(Channel, Vec<u8>)>,
    status: &BytesPublisher,
    telemetry: &BytesPublisher,
    stall: Duration,
) {
    while let Ok((channel, message)) = rx.recv() {
        let result = match channel {
            Channel::Status => status.put(&message),
            Channel::Telemetry => {
                if !stall.is_zero() {
                    std::thread::sleep(stall);
                }
                telemetry.put(&message)
            }
        };
        if let Err(err) = result {
            tracing::debug!("car outbox: {channel:?} not sent: {err}");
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
