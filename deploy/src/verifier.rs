//! The verifier thread of a car: it takes raw policy messages from the [`Mailbox`], checks
//! each against the policy newest so far, stores the accepted one and hands it to the control
//! loop; rejections are published on the car's status key at once.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use llpm_transport::net::BytesPublisher;
use serde_json::{json, Value};

use crate::policy_update::{PolicyCheck, VerifiedPolicy};
use crate::store::PolicyStore;
use crate::vehicle::Waker;
use crate::wire::Control;

/// What the subscriber callbacks and the verifier share with the loop.
#[derive(Default)]
pub(crate) struct Mailbox {
    /// Raw policy messages and when they arrived, for the verifier.
    pub(crate) raw: Mutex<VecDeque<(Vec<u8>, Instant)>>,
    pub(crate) raw_ready: Condvar,
    /// A verified policy for the loop to swap in at the next cycle.
    pub(crate) verified: Mutex<Option<(VerifiedPolicy, Instant)>>,
    /// Policy events (rejections) for the loop to log.
    pub(crate) events: Mutex<Vec<Value>>,
    /// Control words, in order.
    pub(crate) controls: Mutex<VecDeque<Control>>,
    /// Ends the verifier.
    pub(crate) closing: AtomicBool,
}

pub(crate) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// Starts the verifier of car `id`; `driving` is the version the car starts with.
pub(crate) fn spawn_verifier(
    mailbox: Arc<Mailbox>,
    waker: Arc<Waker>,
    status: Arc<BytesPublisher>,
    check: PolicyCheck,
    store: PolicyStore,
    id: u32,
    driving: Option<u64>,
) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut accepted = driving;
        loop {
            let next = {
                let mut raw = lock(&mailbox.raw);
                loop {
                    if mailbox.closing.load(Ordering::Acquire) {
                        return;
                    }
                    if let Some(next) = raw.pop_front() {
                        break next;
                    }
                    raw = mailbox
                        .raw_ready
                        .wait_timeout(raw, Duration::from_millis(200))
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                }
            };
            let (bytes, arrived) = next;
            let result = check
                .verify(&bytes, accepted)
                .map_err(|e| e.to_string())
                .and_then(|v| {
                    store
                        .save(&bytes)
                        .map(|()| v)
                        .map_err(|e| format!("not stored, so not taken: {e}"))
                });
            match result {
                Ok(verified) => {
                    accepted = Some(verified.version);
                    *lock(&mailbox.verified) = Some((verified, arrived));
                }
                Err(reason) => {
                    let version = llpm_transport::WeightsHeader::from_bytes(&bytes)
                        .map(|h| h.version)
                        .ok();
                    tracing::warn!("car {id}: policy rejected: {reason}");
                    let event = json!({
                        "car": id, "event": "policy", "accepted": false,
                        "version": version, "reason": reason,
                    });
                    let _ = status.put(event.to_string().as_bytes());
                    lock(&mailbox.events).push(event);
                }
            }
            waker.notify();
        }
    })
}
