//! The verifier thread of a car: it takes raw policy messages from the [`Mailbox`], checks
//! each against the policy driving and the car's history ([`CarState`]: no version at or
//! below the highest accepted, a rollback once), stores the accepted one and the new state,
//! and hands the policy to the control loop. Rejections go to the loop, which counts and
//! reports them (rate-limited); a store failure stops the car.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use serde_json::{json, Value};

use crate::policy_update::{PolicyCheck, VerifiedPolicy, VersionRule};
use crate::store::{CarState, PolicyStore};
use crate::vehicle::Waker;

/// What the subscriber callbacks and the verifier share with the loop.
#[derive(Default)]
pub(crate) struct Mailbox {
    /// Raw policy messages and when they arrived, for the verifier.
    pub(crate) raw: Mutex<VecDeque<(Vec<u8>, Instant)>>,
    pub(crate) raw_ready: Condvar,
    /// A verified policy for the loop to swap in at the next cycle.
    pub(crate) verified: Mutex<Option<(VerifiedPolicy, Instant)>>,
    /// Policy events (rejections) for the loop to count and log.
    pub(crate) events: Mutex<Vec<Value>>,
    /// What the verifier could not store: the loop latches a stop.
    pub(crate) store_failures: Mutex<Vec<String>>,
    /// Raw control records, in order (verified by the loop); at most [`CONTROL_QUEUE`].
    pub(crate) controls: Mutex<VecDeque<Vec<u8>>>,
    /// Control messages dropped unread: the queue was full, or longer than a record.
    pub(crate) controls_dropped: std::sync::atomic::AtomicU64,
    /// Ends the verifier.
    pub(crate) closing: AtomicBool,
}

/// Control records waiting for the loop; more are dropped (counted).
pub(crate) const CONTROL_QUEUE: usize = 64;

pub(crate) fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// What the verifier thread works with.
pub(crate) struct Verifier {
    pub(crate) mailbox: Arc<Mailbox>,
    pub(crate) waker: Arc<Waker>,
    pub(crate) check: PolicyCheck,
    pub(crate) store: PolicyStore,
    pub(crate) state: Arc<Mutex<CarState>>,
}

/// Starts the verifier; `driving` is the version the car starts with.
pub(crate) fn spawn_verifier(v: Verifier, driving: Option<u64>) -> JoinHandle<()> {
    std::thread::spawn(move || {
        let mut accepted = driving;
        while let Some((bytes, arrived)) = next_message(&v.mailbox) {
            match verify_and_store(&v, &bytes, accepted) {
                Ok(verified) => {
                    accepted = Some(verified.version);
                    *lock(&v.mailbox.verified) = Some((verified, arrived));
                }
                Err(reason) => {
                    let version = llpm_transport::WeightsHeader::from_bytes(&bytes)
                        .map(|h| h.version)
                        .ok();
                    // Reported by the loop, a few per window.
                    lock(&v.mailbox.events).push(json!({
                        "event": "policy", "accepted": false,
                        "version": version, "reason": reason,
                    }));
                }
            }
            v.waker.notify();
        }
    })
}

/// The next raw message, or `None` once the car closes.
fn next_message(mailbox: &Mailbox) -> Option<(Vec<u8>, Instant)> {
    let mut raw = lock(&mailbox.raw);
    loop {
        if mailbox.closing.load(Ordering::Acquire) {
            return None;
        }
        if let Some(next) = raw.pop_front() {
            return Some(next);
        }
        raw = mailbox
            .raw_ready
            .wait_timeout(raw, Duration::from_millis(200))
            .unwrap_or_else(|e| e.into_inner())
            .0;
    }
}

/// Verifies one message against the version driving and the car's history; an accepted one
/// is stored, then the history, before the loop may take it.
fn verify_and_store(
    v: &Verifier,
    bytes: &[u8],
    driving: Option<u64>,
) -> Result<VerifiedPolicy, String> {
    let mut state = lock(&v.state);
    let verified = v
        .check
        .verify(
            bytes,
            VersionRule::New {
                driving,
                state: &state,
            },
        )
        .map_err(|e| e.to_string())?;
    let mut next = state.clone();
    next.accepted(
        verified.version,
        verified.rollback.then_some(verified.sha256.as_str()),
    );
    let stored = v.store.save(bytes).and_then(|()| v.store.save_state(&next));
    if let Err(err) = stored {
        let reason = format!("not stored, so not taken: {err}");
        lock(&v.mailbox.store_failures).push(reason.clone());
        return Err(reason);
    }
    *state = next;
    Ok(verified)
}
