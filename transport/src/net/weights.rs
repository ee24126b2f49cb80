//! The Zenoh weights roles: the learner's [`WeightsPublisher`] (puts on `llpm/<run>/weights` and
//! answers queries on that key with the latest message put, so that late-joining actors catch
//! up) and an actor's [`NetWeightsSource`] (the subscriber, and those queries).

use std::fmt;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use zenoh::bytes::ZBytes;
use zenoh::key_expr::KeyExpr;
use zenoh::query::Queryable;
use zenoh::{Session, Wait};

use super::{BytesPublisher, NetError, NetSession, Subscription};
use crate::inbox::{inbox, Inbox, InboxCapacity, Overflow};
use crate::roles::{DrainedWeights, WeightsSink, WeightsSource};
use crate::weights::{self, WEIGHTS_HEADER_BYTES};
use crate::{TransportError, WeightsHeader};

/// Silence after which a [`NetWeightsSource`] asks the learner's queryable, and the least time
/// between two such queries.
const FETCH_AFTER: Duration = Duration::from_secs(1);
/// How long such a query waits for the learner's answer.
const FETCH_TIMEOUT: Duration = Duration::from_millis(500);

/// Weights queries the learner's queryable answers at once, and per second after that: a
/// fleet's actors ask when they join and after a silence, a few times each; beyond that the
/// query gets no answer (the asker tries again), so that nobody who may query can make the
/// learner send its weights in a loop.
const QUERY_BURST: f64 = 32.0;
const QUERY_PER_S: f64 = 16.0;

/// A token bucket: `burst` at once, `per_s` per second after that.
#[derive(Debug, Clone)]
pub(super) struct RateLimit {
    tokens: f64,
    burst: f64,
    per_s: f64,
    last: Instant,
}

impl RateLimit {
    pub(super) fn new(burst: f64, per_s: f64, now: Instant) -> Self {
        Self {
            tokens: burst,
            burst,
            per_s,
            last: now,
        }
    }

    /// Whether one more may go at `now` (taking its token).
    pub(super) fn allow(&mut self, now: Instant) -> bool {
        let elapsed = now.saturating_duration_since(self.last).as_secs_f64();
        self.tokens = (self.tokens + elapsed * self.per_s).min(self.burst);
        self.last = now;
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// The learner's weights publisher: publishes on `llpm/<run>/weights` and answers queries on that
/// key with the latest message put (at most 32 at once and 16 per second after that; with TLS,
/// access control lets only the admitted actors' certificates and routers ask). Dropping it
/// undeclares both.
pub struct WeightsPublisher {
    // Declared before `inner` so the queryable goes before the session handle held by `inner`.
    _queryable: Queryable<()>,
    inner: BytesPublisher,
    latest: Arc<Mutex<Option<ZBytes>>>,
    /// The last message encoded by [`WeightsSink::publish`].
    encoded: Vec<u8>,
}

impl fmt::Debug for WeightsPublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("WeightsPublisher")
            .field("key", &self.inner.key())
            .finish()
    }
}

impl WeightsPublisher {
    /// Declares the queryable on `key` (that of `inner`) answering every query with the latest
    /// bytes put (none before the first put).
    pub(super) fn declare(
        session: &Session,
        key: KeyExpr<'static>,
        inner: BytesPublisher,
    ) -> Result<Self, NetError> {
        let latest: Arc<Mutex<Option<ZBytes>>> = Arc::new(Mutex::new(None));
        let queryable = {
            let latest = Arc::clone(&latest);
            let reply_key = key.clone();
            let limit = Mutex::new(RateLimit::new(QUERY_BURST, QUERY_PER_S, Instant::now()));
            session
                .declare_queryable(key.clone())
                .callback(move |query| {
                    let allowed = limit
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .allow(Instant::now());
                    if !allowed {
                        tracing::debug!(key = %reply_key, "weights query over the rate limit: not answered");
                        return;
                    }
                    let payload = latest
                        .lock()
                        .unwrap_or_else(PoisonError::into_inner)
                        .clone();
                    // Replies travel with the query's QoS; our queries ask for Block.
                    if let Some(payload) = payload {
                        if let Err(e) = query.reply(reply_key.clone(), payload).wait() {
                            tracing::warn!(key = %reply_key, error = %e, "weights reply failed");
                        }
                    }
                })
                .wait()
                .map_err(NetError::declare("queryable", &key))?
        };
        Ok(Self {
            _queryable: queryable,
            inner,
            latest,
            encoded: Vec::new(),
        })
    }

    /// Publishes `msg` to the current subscribers and keeps it as the answer to later queries.
    pub fn put(&self, msg: &[u8]) -> Result<(), NetError> {
        let bytes = ZBytes::from(msg);
        // Shares the buffer; stored first so a query racing with this put gets the new weights.
        *self.latest.lock().unwrap_or_else(PoisonError::into_inner) = Some(bytes.clone());
        self.inner.put_bytes(bytes)
    }

    /// The weights key expression.
    pub fn key(&self) -> &str {
        self.inner.key()
    }

    /// Whether at least one weights subscriber is currently known.
    pub fn has_subscribers(&self) -> bool {
        self.inner.has_subscribers()
    }

    /// Waits until a weights subscriber is known or `timeout` passes; returns the final state.
    pub fn wait_for_subscribers(&self, timeout: Duration) -> bool {
        self.inner.wait_for_subscribers(timeout)
    }
}

impl WeightsSink for WeightsPublisher {
    fn publish(&mut self, header: &WeightsHeader, parts: [&[u8]; 3]) -> Result<(), TransportError> {
        weights::encode(header, parts, &mut self.encoded);
        Ok(self.put(&self.encoded)?)
    }
}

/// An actor's weights source over Zenoh: the subscriber on `llpm/<run>/weights` (its callback
/// copies each message into an inbox), and queries of the learner's queryable for the latest
/// message, which a late joiner needs and a put that raced the subscriber's declaration lost.
#[derive(Debug)]
pub struct NetWeightsSource {
    // Undeclared before the inbox goes.
    _subscription: Subscription,
    inbox: Inbox<Vec<u8>>,
    session: NetSession,
    /// The queryable's answer, handed out before what the inbox holds (which came later).
    fetched: Option<Vec<u8>>,
    /// When a message last came, from either; `None` before the first.
    last_message: Option<Instant>,
    /// When the queryable was last asked.
    last_fetch: Option<Instant>,
}

impl NetWeightsSource {
    /// Subscribes to the weights of the session's run, queueing up to `capacity` messages.
    ///
    /// # Errors
    /// The declaration's [`NetError`].
    pub fn open(session: &NetSession, capacity: InboxCapacity) -> Result<Self, NetError> {
        let (tx, inbox) = inbox(capacity, Overflow::DropOldest, "zenoh weights subscriber");
        let subscription = session.subscribe_weights(move |payload| {
            tx.send_copy(payload.len(), || payload.to_vec());
        })?;
        Ok(Self {
            _subscription: subscription,
            inbox,
            session: session.handle(),
            fetched: None,
            last_message: None,
            last_fetch: None,
        })
    }

    /// Asks the learner's queryable for the latest weights, waiting up to `timeout`.
    fn fetch(&mut self, timeout: Duration) -> Result<(), TransportError> {
        self.last_fetch = Some(Instant::now());
        if let Some(bytes) = self.session.fetch_weights(timeout)? {
            self.last_message = Some(Instant::now());
            self.fetched = Some(bytes);
        }
        Ok(())
    }
}

impl WeightsSource for NetWeightsSource {
    fn drain(
        &mut self,
        visit: &mut dyn FnMut(DrainedWeights<'_>),
    ) -> Result<usize, TransportError> {
        let mut n = 0;
        let mut next = self.fetched.take();
        loop {
            let bytes = match next.take() {
                Some(bytes) => bytes,
                None => match self.inbox.try_next()? {
                    Some(bytes) => bytes,
                    None => break,
                },
            };
            self.last_message = Some(Instant::now());
            visit(WeightsHeader::from_bytes(&bytes).map(|h| (h, &bytes[WEIGHTS_HEADER_BYTES..])));
            n += 1;
        }
        Ok(n)
    }

    fn wait(&mut self, timeout: Duration) -> Result<(), TransportError> {
        if self.fetched.is_some() || self.inbox.has_pending() {
            return Ok(());
        }
        let elapsed = |t: Option<Instant>| t.map_or(Duration::MAX, |t| t.elapsed());
        match self.last_message {
            // Nothing yet: a late joiner asks for the current weights all the wait long
            // (the query repeats every 50 ms until the learner answers).
            None => {
                self.fetch(timeout)?;
                if self.fetched.is_some() {
                    return Ok(());
                }
                self.inbox.wait(Duration::ZERO)
            }
            // Silent for a while: a put may have been lost; ask, at most once per period.
            Some(_)
                if elapsed(self.last_message) > FETCH_AFTER
                    && elapsed(self.last_fetch) > FETCH_AFTER =>
            {
                self.fetch(FETCH_TIMEOUT)?;
                if self.fetched.is_some() {
                    return Ok(());
                }
                self.inbox.wait(timeout)
            }
            Some(_) => self.inbox.wait(timeout),
        }
    }

    fn dropped(&self) -> u64 {
        self.inbox.dropped()
    }

    fn link_status(&self) -> Option<String> {
        Some(self.session.link_status())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_queries_are_answered_in_a_burst_then_at_a_steady_rate() {
        let t0 = Instant::now();
        let mut limit = RateLimit::new(QUERY_BURST, QUERY_PER_S, t0);
        let answered = (0..1000).filter(|_| limit.allow(t0)).count();
        assert_eq!(answered, 32, "a flood at one instant gets the burst");
        // One second later: 16 more, not another burst.
        let t1 = t0 + Duration::from_secs(1);
        assert_eq!((0..1000).filter(|_| limit.allow(t1)).count(), 16);
        // A long quiet refills the burst, no more.
        let t2 = t1 + Duration::from_secs(3600);
        assert_eq!((0..1000).filter(|_| limit.allow(t2)).count(), 32);
    }
}
