//! Zenoh sessions: weights and rollouts between hosts.
//!
//! One [`NetSession`] per llpm process, scoped to a run: every key expression lives under
//! `llpm/<run>/`. The learner publishes weights on `llpm/<run>/weights` (and answers queries on
//! the same key with the latest weights it put, so late-joining actors catch up); remote actors
//! publish rollouts on `llpm/<run>/rollouts/<actor>` and the learner subscribes to
//! `llpm/<run>/rollouts/*`.
//!
//! Everything here uses zenoh's synchronous API (`zenoh::Wait`); callbacks run on zenoh's own
//! threads, so they should copy what they need (see [`Payload::copy_into`]) and return quickly.
//!
//! Delivery notes:
//! * all data is published with [`CongestionControl::Block`]: with zenoh's default (`Drop`),
//!   large fragmented messages are silently lost under back-pressure;
//! * zenoh only sends a put to subscribers it already knows of: a put made before the remote
//!   subscriber's declaration has arrived is dropped, not queued. Use
//!   [`BytesPublisher::wait_for_subscribers`] / [`WeightsPublisher::wait_for_subscribers`] when the
//!   first messages matter, and [`NetSession::fetch_weights`] for the latest weights.

use std::fmt;
use std::sync::{Arc, Mutex, PoisonError};
use std::time::{Duration, Instant};

use zenoh::bytes::ZBytes;
use zenoh::config::{EndPoint, WhatAmI};
use zenoh::key_expr::KeyExpr;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

/// Link protocols compiled into this build's zenoh (`features = ["transport_tcp"]`).
const SUPPORTED_PROTOCOLS: &[&str] = &["tcp"];

/// Pause between two weights queries while no learner answers ([`NetSession::fetch_weights`]).
const FETCH_RETRY: Duration = Duration::from_millis(50);

/// Polling period of `wait_for_subscribers`.
const MATCH_POLL: Duration = Duration::from_millis(10);

/// `[transport.zenoh]` config table.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ZenohConfig {
    /// "peer" (default) or "client" (connect to a router) or "router".
    pub mode: String,
    /// Endpoints to listen on, e.g. ["tcp/127.0.0.1:7447"]; empty: none.
    pub listen: Vec<String>,
    /// Endpoints to connect to.
    pub connect: Vec<String>,
    /// Multicast scouting (default false).
    pub multicast_scouting: bool,
}

impl Default for ZenohConfig {
    fn default() -> Self {
        Self {
            mode: "peer".to_owned(),
            listen: Vec::new(),
            connect: Vec::new(),
            multicast_scouting: false,
        }
    }
}

/// Errors of the Zenoh layer; each names the config field, endpoint or key expression at fault.
#[derive(Debug, thiserror::Error)]
pub enum NetError {
    /// A `[transport.zenoh]` field (or the zenoh config key derived from it) is invalid.
    #[error("zenoh: invalid transport.zenoh.{field}: {reason}")]
    Config {
        /// The offending field, e.g. `mode`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// An endpoint string in `listen` or `connect` is malformed or unsupported.
    #[error("zenoh: invalid endpoint {endpoint:?} in transport.zenoh.{field}: {reason}")]
    Endpoint {
        /// `listen` or `connect`.
        field: &'static str,
        /// The endpoint as written in the config.
        endpoint: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Zenoh could not listen on an endpoint (address in use, unknown host, ...).
    #[error("zenoh: cannot listen on {endpoint}: {reason}")]
    Listen {
        /// The endpoint(s) that could not be listened on.
        endpoint: String,
        /// Zenoh's error.
        reason: String,
    },
    /// Zenoh could not connect to the configured endpoints (client mode fails when no router is
    /// reachable at open time; peers keep retrying in the background instead).
    #[error("zenoh: cannot connect to {endpoints}: {reason}")]
    Connect {
        /// The configured connect endpoints, comma-separated.
        endpoints: String,
        /// Zenoh's error.
        reason: String,
    },
    /// Opening the session failed for another reason.
    #[error("zenoh: cannot open a {mode} session: {reason}")]
    Open {
        /// The session mode.
        mode: String,
        /// Zenoh's error.
        reason: String,
    },
    /// The run string does not make a valid key expression.
    #[error("zenoh: invalid key expression {key:?}: {reason}")]
    KeyExpr {
        /// The key expression (or run string) at fault.
        key: String,
        /// What is wrong with it.
        reason: String,
    },
    /// Declaring a publisher, subscriber or queryable failed.
    #[error("zenoh: cannot declare a {what} on {key}: {reason}")]
    Declare {
        /// `publisher`, `subscriber` or `queryable`.
        what: &'static str,
        /// The key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
    /// A put failed (typically: the session is closed).
    #[error("zenoh: put on {key} failed: {reason}")]
    Put {
        /// The key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
    /// A query failed to be sent (typically: the session is closed).
    #[error("zenoh: query on {key} failed: {reason}")]
    Query {
        /// The key expression.
        key: String,
        /// Zenoh's error.
        reason: String,
    },
    /// Closing the session failed.
    #[error("zenoh: closing session {zid} failed: {reason}")]
    Close {
        /// The session's zenoh id.
        zid: String,
        /// Zenoh's error.
        reason: String,
    },
}

/// One Zenoh session of an llpm process, scoped to a run: keys are `llpm/<run>/...`.
///
/// The underlying zenoh session is shared (reference-counted) with the publishers and
/// subscriptions made from it and with [`NetSession::for_run`] siblings: it closes when the last
/// of them is dropped, or at once with [`NetSession::close`].
pub struct NetSession {
    session: Session,
    /// `llpm/<run>`.
    prefix: String,
}

impl fmt::Debug for NetSession {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("NetSession")
            .field("zid", &self.zid())
            .field("prefix", &self.prefix)
            .finish()
    }
}

impl NetSession {
    /// Opens a session with exactly the config's endpoints (also disable the default listen
    /// endpoints zenoh would add, disable gossip/multicast when scouting is off, as far as
    /// sensible). `run` is a key-safe string (hex run id).
    ///
    /// Endpoints are checked before zenoh sees them (`<protocol>/<host>:<port>`, protocol `tcp`).
    /// A listen failure is an error. In peer mode, connect endpoints that are not reachable yet
    /// are retried in the background (open returns after at most ~0.5 s); in client mode open
    /// fails if no router is reachable.
    pub fn open(config: &ZenohConfig, run: &str) -> Result<Self, NetError> {
        let prefix = run_prefix(run)?;
        let (mode, zconfig) = zenoh_config(config)?;
        let session = zenoh::open(zconfig)
            .wait()
            .map_err(|e| open_error(config, mode, &e.to_string()))?;
        tracing::debug!(
            zid = %session.zid(),
            mode = %mode,
            listen = ?config.listen,
            connect = ?config.connect,
            "zenoh session open"
        );
        Ok(Self { session, prefix })
    }

    /// Another view of the same zenoh session scoped to a different run (no new connection).
    pub fn for_run(&self, run: &str) -> Result<Self, NetError> {
        Ok(Self {
            session: self.session.clone(),
            prefix: run_prefix(run)?,
        })
    }

    /// Key expressions used: `llpm/<run>/weights`, `llpm/<run>/rollouts/<actor>`.
    pub fn weights_key(&self) -> String {
        format!("{}/weights", self.prefix)
    }

    /// `llpm/<run>/rollouts/<actor>`: where remote actor `actor` publishes its rollouts.
    pub fn rollouts_key(&self, actor: u32) -> String {
        format!("{}/rollouts/{actor}", self.prefix)
    }

    /// Learner side: a publisher on the weights key (CongestionControl::Block, reliable) plus a
    /// queryable on the same key answering every query with the latest bytes put (none before the
    /// first put).
    pub fn weights_publisher(&self) -> Result<WeightsPublisher, NetError> {
        let key = key_expr(self.weights_key())?;
        let publisher = self.declare_publisher(&key)?;
        let latest: Arc<Mutex<Option<ZBytes>>> = Arc::new(Mutex::new(None));
        let queryable = {
            let latest = Arc::clone(&latest);
            let reply_key = key.clone();
            self.session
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
                .map_err(|e| NetError::Declare {
                    what: "queryable",
                    key: key.to_string(),
                    reason: e.to_string(),
                })?
        };
        Ok(WeightsPublisher {
            inner: BytesPublisher {
                publisher,
                key,
                _session: self.session.clone(),
            },
            latest,
            _queryable: queryable,
        })
    }

    /// Actor side: a subscriber calling `on_msg` with each weights message's payload.
    pub fn subscribe_weights<F: Fn(Payload<'_>) + Send + Sync + 'static>(
        &self,
        on_msg: F,
    ) -> Result<Subscription, NetError> {
        self.subscribe(self.weights_key(), move |sample| {
            on_msg(Payload {
                bytes: sample.payload(),
            })
        })
    }

    /// Actor side: queries the latest weights (the learner's queryable); `Ok(None)` on timeout /
    /// no answer.
    ///
    /// Waits up to `timeout` for an answer: while no learner answers (not connected yet, or no
    /// weights put yet) the query is repeated every 50 ms until `timeout` has passed.
    pub fn fetch_weights(&self, timeout: Duration) -> Result<Option<Vec<u8>>, NetError> {
        let key = key_expr(self.weights_key())?;
        let deadline = Instant::now() + timeout;
        loop {
            let remaining = deadline.saturating_duration_since(Instant::now());
            if remaining.is_zero() {
                return Ok(None);
            }
            let replies = self
                .session
                .get(key.clone())
                .congestion_control(CongestionControl::Block)
                .timeout(remaining)
                .wait()
                .map_err(|e| NetError::Query {
                    key: key.to_string(),
                    reason: e.to_string(),
                })?;
            // The reply channel disconnects once the query is finalised (every queryable
            // answered, none matched, or zenoh's own timeout); the extra second only guards
            // against a stuck finalisation.
            loop {
                match replies.recv_deadline(deadline + Duration::from_secs(1)) {
                    Ok(Some(reply)) => match reply.result() {
                        Ok(sample) => {
                            let mut out = Vec::new();
                            Payload {
                                bytes: sample.payload(),
                            }
                            .copy_into(&mut out);
                            return Ok(Some(out));
                        }
                        Err(e) => {
                            let reason =
                                String::from_utf8_lossy(&e.payload().to_bytes()).into_owned();
                            tracing::warn!(key = %key, %reason, "weights query answered with an error");
                        }
                    },
                    Ok(None) => return Ok(None),
                    Err(_) => break,
                }
            }
            let remaining = deadline.saturating_duration_since(Instant::now());
            std::thread::sleep(FETCH_RETRY.min(remaining));
        }
    }

    /// Remote actor side: a publisher on `rollouts/<actor>` (CongestionControl::Block).
    pub fn rollout_publisher(&self, actor: u32) -> Result<BytesPublisher, NetError> {
        let key = key_expr(self.rollouts_key(actor))?;
        let publisher = self.declare_publisher(&key)?;
        Ok(BytesPublisher {
            publisher,
            key,
            _session: self.session.clone(),
        })
    }

    /// Learner side: a subscriber on `llpm/<run>/rollouts/*` calling `on_msg` with (actor key
    /// suffix parsed as u32 if possible, payload).
    pub fn subscribe_rollouts<F: Fn(Option<u32>, Payload<'_>) + Send + Sync + 'static>(
        &self,
        on_msg: F,
    ) -> Result<Subscription, NetError> {
        let strip = format!("{}/rollouts/", self.prefix);
        self.subscribe(format!("{}/rollouts/*", self.prefix), move |sample| {
            let actor = sample
                .key_expr()
                .as_str()
                .strip_prefix(strip.as_str())
                .and_then(|suffix| suffix.parse::<u32>().ok());
            on_msg(
                actor,
                Payload {
                    bytes: sample.payload(),
                },
            )
        })
    }

    /// The session's own zenoh id as a string, and the number of peers/routers currently
    /// connected (for tests and logs).
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// Number of peers and routers this session has a transport to. Clients connected to a
    /// router session are not counted (zenoh's stable API does not list them).
    pub fn connected_peers(&self) -> usize {
        let info = self.session.info();
        info.peers_zid().wait().count() + info.routers_zid().wait().count()
    }

    /// Closes the zenoh session now, even if publishers or subscriptions made from it (or
    /// [`NetSession::for_run`] siblings) are still alive: they stop working (puts then fail).
    /// Dropping every handle closes the session too; this only makes it explicit and reports
    /// errors.
    pub fn close(self) -> Result<(), NetError> {
        self.session.close().wait().map_err(|e| NetError::Close {
            zid: self.zid(),
            reason: e.to_string(),
        })
    }

    fn declare_publisher(&self, key: &KeyExpr<'static>) -> Result<Publisher<'static>, NetError> {
        self.session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(|e| NetError::Declare {
                what: "publisher",
                key: key.to_string(),
                reason: e.to_string(),
            })
    }

    fn subscribe(
        &self,
        key: String,
        callback: impl Fn(Sample) + Send + Sync + 'static,
    ) -> Result<Subscription, NetError> {
        let key = key_expr(key)?;
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(callback)
            .wait()
            .map_err(|e| NetError::Declare {
                what: "subscriber",
                key: key.to_string(),
                reason: e.to_string(),
            })?;
        Ok(Subscription {
            _subscriber: subscriber,
            key,
            _session: self.session.clone(),
        })
    }
}

/// A publisher of opaque byte messages on one key (CongestionControl::Block). Keeps the session
/// open while alive; dropping it undeclares it.
pub struct BytesPublisher {
    // Field order matters: the publisher is undeclared before the session handle is released.
    publisher: Publisher<'static>,
    key: KeyExpr<'static>,
    _session: Session,
}

impl fmt::Debug for BytesPublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("BytesPublisher")
            .field("key", &self.key.as_str())
            .finish()
    }
}

impl BytesPublisher {
    /// Publishes `msg` (copied once into a zenoh buffer). Blocks while the link's queues are full
    /// rather than dropping. Succeeds even when nobody is subscribed (the message is then lost).
    pub fn put(&self, msg: &[u8]) -> Result<(), NetError> {
        self.put_bytes(ZBytes::from(msg))
    }

    /// The key expression published on.
    pub fn key(&self) -> &str {
        self.key.as_str()
    }

    /// Whether at least one subscriber matching this publisher's key is currently known.
    pub fn has_subscribers(&self) -> bool {
        match self.publisher.matching_status().wait() {
            Ok(status) => status.matching(),
            Err(e) => {
                tracing::warn!(key = %self.key, error = %e, "matching status unavailable");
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

    fn put_bytes(&self, bytes: ZBytes) -> Result<(), NetError> {
        self.publisher.put(bytes).wait().map_err(|e| NetError::Put {
            key: self.key.to_string(),
            reason: e.to_string(),
        })
    }
}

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

/// A received payload, possibly in fragments.
#[derive(Clone, Copy)]
pub struct Payload<'a> {
    bytes: &'a ZBytes,
}

impl fmt::Debug for Payload<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Payload")
            .field("len", &self.len())
            .field("slices", &self.slices().count())
            .finish()
    }
}

impl<'a> Payload<'a> {
    /// Total length in bytes.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether the payload is empty.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Copies the payload into `out` (resized to len), reading fragment by fragment.
    pub fn copy_into(&self, out: &mut Vec<u8>) {
        out.clear();
        out.reserve(self.len());
        for slice in self.slices() {
            out.extend_from_slice(slice);
        }
    }

    /// The payload's fragments, in order.
    pub fn slices(&self) -> impl Iterator<Item = &'a [u8]> + 'a {
        self.bytes.slices()
    }

    /// The payload as a new vector.
    pub fn to_vec(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.copy_into(&mut out);
        out
    }
}

/// Keeps a subscriber alive; dropping it undeclares it.
pub struct Subscription {
    // Field order matters: the subscriber is undeclared before the session handle is released.
    _subscriber: Subscriber<()>,
    key: KeyExpr<'static>,
    _session: Session,
}

impl fmt::Debug for Subscription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscription")
            .field("key", &self.key.as_str())
            .finish()
    }
}

impl Subscription {
    /// The key expression subscribed to.
    pub fn key(&self) -> &str {
        self.key.as_str()
    }
}

/// `llpm/<run>`, after checking `run` is one plain key chunk.
fn run_prefix(run: &str) -> Result<String, NetError> {
    let bad = |reason: &str| NetError::KeyExpr {
        key: format!("llpm/{run}"),
        reason: format!("run {run:?} {reason}"),
    };
    if run.is_empty() {
        return Err(bad("is empty"));
    }
    if let Some(c) = run
        .chars()
        .find(|c| matches!(c, '/' | '*' | '$' | '?' | '#'))
    {
        return Err(bad(&format!("contains {c:?}")));
    }
    let prefix = format!("llpm/{run}");
    key_expr(prefix.clone())?;
    Ok(prefix)
}

fn key_expr(key: String) -> Result<KeyExpr<'static>, NetError> {
    KeyExpr::try_from(key.clone()).map_err(|e| NetError::KeyExpr {
        key,
        reason: e.to_string(),
    })
}

/// Translates our config into zenoh's, with nothing zenoh would add by default.
fn zenoh_config(config: &ZenohConfig) -> Result<(WhatAmI, zenoh::Config), NetError> {
    let mode = match config.mode.as_str() {
        "peer" => WhatAmI::Peer,
        "client" => WhatAmI::Client,
        "router" => WhatAmI::Router,
        other => {
            return Err(NetError::Config {
                field: "mode".to_owned(),
                reason: format!(
                    "unknown mode {other:?} (expected \"peer\", \"client\" or \"router\")"
                ),
            })
        }
    };
    for endpoint in &config.listen {
        check_endpoint("listen", endpoint)?;
    }
    for endpoint in &config.connect {
        check_endpoint("connect", endpoint)?;
    }
    if mode == WhatAmI::Client && config.connect.is_empty() && !config.multicast_scouting {
        return Err(NetError::Config {
            field: "connect".to_owned(),
            reason: "client mode needs a router endpoint to connect to (or multicast_scouting)"
                .to_owned(),
        });
    }

    let mut zconfig = zenoh::Config::default();
    let mut set = |key: &str, value: serde_json::Value| {
        zconfig
            .insert_json5(key, &value.to_string())
            .map_err(|e| NetError::Config {
                field: format!("{} (zenoh key {key})", field_of(key)),
                reason: e.to_string(),
            })
    };
    set("mode", serde_json::json!(config.mode))?;
    // An explicit list (possibly empty) replaces zenoh's mode-dependent default listeners
    // (`tcp/[::]:0` for peers, `tcp/[::]:7447` for routers).
    set("listen/endpoints", serde_json::json!(config.listen))?;
    set("connect/endpoints", serde_json::json!(config.connect))?;
    set(
        "scouting/multicast/enabled",
        serde_json::json!(config.multicast_scouting),
    )?;
    if !config.multicast_scouting {
        // No discovery beyond the configured endpoints: peers connected to the same node do not
        // learn about (and auto-connect to) each other.
        set("scouting/gossip/enabled", serde_json::json!(false))?;
    }
    Ok((mode, zconfig))
}

/// Our config field name for a zenoh config key.
fn field_of(zenoh_key: &str) -> &'static str {
    if zenoh_key.starts_with("listen") {
        "listen"
    } else if zenoh_key.starts_with("connect") {
        "connect"
    } else if zenoh_key.starts_with("scouting") {
        "multicast_scouting"
    } else {
        "mode"
    }
}

/// Checks `<protocol>/<host>:<port>[?metadata][#config]` with a compiled-in protocol, without
/// resolving the host.
fn check_endpoint(field: &'static str, endpoint: &str) -> Result<(), NetError> {
    let bad = |reason: String| NetError::Endpoint {
        field,
        endpoint: endpoint.to_owned(),
        reason,
    };
    let parsed: EndPoint = endpoint.parse().map_err(|e| bad(format!("{e}")))?;
    let protocol = parsed.protocol().as_str();
    if !SUPPORTED_PROTOCOLS.contains(&protocol) {
        return Err(bad(format!(
            "unsupported protocol {protocol:?} (this build supports: {})",
            SUPPORTED_PROTOCOLS.join(", ")
        )));
    }
    let address = parsed.address().as_str();
    let expect = || bad(format!("address {address:?} is not <host>:<port>"));
    let (host, port) = address.rsplit_once(':').ok_or_else(expect)?;
    port.parse::<u16>()
        .map_err(|_| bad(format!("port {port:?} is not a number in 0..=65535")))?;
    let host_ok = if let Some(inner) = host.strip_prefix('[') {
        inner
            .strip_suffix(']')
            .is_some_and(|ip| ip.parse::<std::net::Ipv6Addr>().is_ok())
    } else {
        !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_'))
    };
    if !host_ok {
        return Err(expect());
    }
    Ok(())
}

/// Names the endpoint(s) behind a failed `zenoh::open`.
fn open_error(config: &ZenohConfig, mode: WhatAmI, message: &str) -> NetError {
    let reason = message.to_owned();
    if message.contains("listener") {
        let endpoint = config
            .listen
            .iter()
            .find(|ep| message.contains(ep.as_str()))
            .cloned()
            .unwrap_or_else(|| config.listen.join(", "));
        return NetError::Listen { endpoint, reason };
    }
    if message.contains("connect") && !config.connect.is_empty() {
        return NetError::Connect {
            endpoints: config.connect.join(", "),
            reason,
        };
    }
    NetError::Open {
        mode: mode.to_string(),
        reason,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_config_defaults_and_toml_shape() {
        let c: ZenohConfig = serde_json::from_str("{}").unwrap();
        assert_eq!(c, ZenohConfig::default());
        assert_eq!(c.mode, "peer");
        assert!(!c.multicast_scouting);
        assert!(serde_json::from_str::<ZenohConfig>(r#"{"lisen": []}"#).is_err());
    }

    #[test]
    fn net_endpoint_checks() {
        for good in [
            "tcp/127.0.0.1:7447",
            "tcp/[::1]:7447",
            "tcp/learner.local:7447",
            "tcp/0.0.0.0:0",
        ] {
            check_endpoint("listen", good).unwrap_or_else(|e| panic!("{good}: {e}"));
        }
        for bad in [
            "tcp/not-an-endpoint",
            "tcp/127.0.0.1",
            "tcp/127.0.0.1:99999",
            "tcp/:7447",
            "udp/127.0.0.1:7447",
            "127.0.0.1:7447",
            "tcp/[::1:7447",
        ] {
            let e = check_endpoint("connect", bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
            assert!(e.contains("transport.zenoh.connect"), "{e}");
        }
    }

    #[test]
    fn net_run_prefix() {
        assert_eq!(run_prefix("00ff").unwrap(), "llpm/00ff");
        for bad in ["", "a/b", "a*", "$x", "a?b", "a#"] {
            assert!(run_prefix(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn net_bad_mode() {
        let c = ZenohConfig {
            mode: "server".into(),
            ..ZenohConfig::default()
        };
        let e = zenoh_config(&c).unwrap_err().to_string();
        assert!(
            e.contains("transport.zenoh.mode") && e.contains("server"),
            "{e}"
        );
    }
}
