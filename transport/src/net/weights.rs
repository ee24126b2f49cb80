//! The learner's [`WeightsPublisher`]: puts on `llpm/<run>/weights` and answers queries on that
//! key with the latest message put, so that late-joining actors catch up.

use std::fmt;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use zenoh::bytes::ZBytes;
use zenoh::key_expr::KeyExpr;
use zenoh::query::Queryable;
use zenoh::{Session, Wait};

use super::{BytesPublisher, NetError};

/// The learner's weights publisher: publishes on `llpm/<run>/weights` and answers queries on that
/// key with the latest message put. Dropping it undeclares both.
pub struct WeightsPublisher {
    // Declared before `inner` so the queryable goes before the session handle held by `inner`.
    _queryable: Queryable<()>,
    inner: BytesPublisher,
    latest: Arc<Mutex<Option<ZBytes>>>,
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
            session
                .declare_queryable(key.clone())
                .callback(move |query| {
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
