//! What a [`NetSession`](super::NetSession) declares on a key: [`BytesPublisher`] and
//! [`Subscription`], each keeping the session open while alive.

use std::fmt;
use std::time::{Duration, Instant};

use zenoh::bytes::ZBytes;
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::{Session, Wait};

use super::NetError;

/// Polling period of `wait_for_subscribers`.
const MATCH_POLL: Duration = Duration::from_millis(10);

/// A zenoh port declared on one key, with a handle on its session.
pub(super) struct Port<T> {
    // Field order matters: the port is undeclared before the session handle is released.
    port: T,
    key: KeyExpr<'static>,
    _session: Session,
}

impl<T> Port<T> {
    pub(super) fn new(port: T, key: KeyExpr<'static>, session: &Session) -> Self {
        Self {
            port,
            key,
            _session: session.clone(),
        }
    }

    fn debug(&self, name: &str, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct(name)
            .field("key", &self.key.as_str())
            .finish()
    }
}

/// A publisher of opaque byte messages on one key (CongestionControl::Block). Keeps the session
/// open while alive; dropping it undeclares it.
pub struct BytesPublisher(Port<Publisher<'static>>);

impl fmt::Debug for BytesPublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug("BytesPublisher", f)
    }
}

impl BytesPublisher {
    pub(super) fn new(port: Port<Publisher<'static>>) -> Self {
        Self(port)
    }

    /// Publishes `msg` (copied once into a zenoh buffer). Blocks while the link's queues are full
    /// rather than dropping. Succeeds even when nobody is subscribed (the message is then lost).
    pub fn put(&self, msg: &[u8]) -> Result<(), NetError> {
        self.put_bytes(ZBytes::from(msg))
    }

    /// The key expression published on.
    pub fn key(&self) -> &str {
        self.0.key.as_str()
    }

    /// Whether at least one subscriber matching this publisher's key is currently known.
    pub fn has_subscribers(&self) -> bool {
        match self.0.port.matching_status().wait() {
            Ok(status) => status.matching(),
            Err(e) => {
                tracing::warn!(key = %self.0.key, error = %e, "matching status unavailable");
                false
            }
        }
    }

    /// Waits until [`Self::has_subscribers`] holds or `timeout` passes; returns the final state.
    pub fn wait_for_subscribers(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        loop {
            if self.has_subscribers() {
                return true;
            }
            let now = Instant::now();
            if now >= deadline {
                return false;
            }
            std::thread::sleep(MATCH_POLL.min(deadline - now));
        }
    }

    pub(super) fn put_bytes(&self, bytes: ZBytes) -> Result<(), NetError> {
        self.0.port.put(bytes).wait().map_err(|e| NetError::Put {
            key: self.0.key.to_string(),
            reason: e.to_string(),
        })
    }
}

/// Keeps a subscriber alive; dropping it undeclares it.
pub struct Subscription(Port<Subscriber<()>>);

impl fmt::Debug for Subscription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug("Subscription", f)
    }
}

impl Subscription {
    pub(super) fn new(port: Port<Subscriber<()>>) -> Self {
        Self(port)
    }

    /// The key expression subscribed to.
    pub fn key(&self) -> &str {
        self.0.key.as_str()
    }
}
