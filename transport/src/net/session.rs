//! [`NetSession`]: one zenoh session of an llpm process, scoped to a run, and what it declares.

use std::fmt;
use std::sync::Arc;
use std::time::{Duration, Instant};

use zenoh::key_expr::KeyExpr;
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Session, Wait};

use super::config::{exposed, open_error, zenoh_config};
use super::ports::Port;
use super::{BytesPublisher, NetError, Payload, Role, Subscription, WeightsPublisher, ZenohConfig};

/// The first chunk of every llpm key expression.
pub(super) const KEY_ROOT: &str = "llpm";
/// The chunk after `llpm/<run>/` of the weights key.
pub(super) const WEIGHTS_CHUNK: &str = "weights";
/// The chunk after `llpm/<run>/` of the rollout keys (`.../rollouts/<actor>`).
pub(super) const ROLLOUTS_CHUNK: &str = "rollouts";

/// Pause between two weights queries while no learner answers ([`NetSession::fetch_weights`]).
const FETCH_RETRY: Duration = Duration::from_millis(50);

/// One Zenoh session of an llpm process, scoped to a run: keys are `llpm/<run>/...`.
///
/// The underlying zenoh session is shared (reference-counted) with the publishers and
/// subscriptions made from it and with [`NetSession::for_run`] siblings: it closes when the last
/// of them is dropped, or at once with [`NetSession::close`].
pub struct NetSession {
    session: Session,
    /// `llpm/<run>`.
    prefix: String,
    /// The endpoints it connects to (for [`NetSession::link_status`]).
    connect: Arc<[String]>,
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
    /// Endpoints are checked before zenoh sees them (`<protocol>/<host>:<port>`, protocol `tcp`
    /// or `tls`), and so are the files of the `tls` table. With `tls`, the session only talks
    /// to holders of a certificate of the same CA, and `role` decides what each common name
    /// may send and receive (see [`Role`]); without it, only loopback endpoints are allowed
    /// unless `insecure` is set (then a warning is logged once: anyone who reaches the
    /// endpoints can join). A listen failure is an error. In peer mode, connect endpoints that are not reachable yet
    /// are retried in the background (open returns after at most ~0.5 s); in client mode open
    /// fails if no router is reachable.
    pub fn open(config: &ZenohConfig, role: Role, run: &str) -> Result<Self, NetError> {
        let prefix = run_prefix(run)?;
        let (mode, zconfig) = zenoh_config(config, role)?;
        let exposed = exposed(config);
        if !exposed.is_empty() {
            // Only with `insecure`: `zenoh_config` refuses such a config otherwise.
            tracing::warn!(
                role = %role,
                "INSECURE (--insecure): zenoh over plain TCP beyond loopback on {exposed:?}: \
                 the links are unauthenticated and unencrypted, and anyone who reaches these \
                 endpoints can join the run (send rollouts, fetch the policy, shut actors \
                 down); use tls/ with `llpm certs` instead"
            );
        } else if config.tls.is_none() && !(config.listen.is_empty() && config.connect.is_empty()) {
            tracing::debug!(role = %role, "zenoh over plain TCP on loopback only");
        }
        let session = zenoh::open(zconfig)
            .wait()
            .map_err(|e| open_error(config, mode, &e.to_string()))?;
        tracing::debug!(
            zid = %session.zid(),
            mode = %mode,
            role = %role,
            tls = config.tls.is_some(),
            listen = ?config.listen,
            connect = ?config.connect,
            "zenoh session open"
        );
        Ok(Self {
            session,
            prefix,
            connect: config.connect.clone().into(),
        })
    }

    /// Another view of the same zenoh session scoped to a different run (no new connection).
    pub fn for_run(&self, run: &str) -> Result<Self, NetError> {
        Ok(Self {
            session: self.session.clone(),
            prefix: run_prefix(run)?,
            connect: self.connect.clone(),
        })
    }

    /// Another handle on this session and run (no new connection).
    pub(super) fn handle(&self) -> Self {
        Self {
            session: self.session.clone(),
            prefix: self.prefix.clone(),
            connect: self.connect.clone(),
        }
    }

    /// Key expressions used: `llpm/<run>/weights`, `llpm/<run>/rollouts/<actor>`.
    pub fn weights_key(&self) -> String {
        format!("{}/{WEIGHTS_CHUNK}", self.prefix)
    }

    /// `llpm/<run>/rollouts/<actor>`: where remote actor `actor` publishes its rollouts.
    pub fn rollouts_key(&self, actor: u32) -> String {
        format!("{}/{ROLLOUTS_CHUNK}/{actor}", self.prefix)
    }

    /// Learner side: a publisher on the weights key (CongestionControl::Block, reliable) plus a
    /// queryable on the same key answering every query with the latest bytes put (none before the
    /// first put).
    pub fn weights_publisher(&self) -> Result<WeightsPublisher, NetError> {
        let key = key_expr(self.weights_key())?;
        let publisher = self.bytes_publisher(key.clone())?;
        WeightsPublisher::declare(&self.session, key, publisher)
    }

    /// Actor side: a subscriber calling `on_msg` with each weights message's payload.
    pub fn subscribe_weights<F: Fn(Payload<'_>) + Send + Sync + 'static>(
        &self,
        on_msg: F,
    ) -> Result<Subscription, NetError> {
        self.subscribe(self.weights_key(), move |sample| {
            on_msg(Payload::new(sample.payload()))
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
                        Ok(sample) => return Ok(Some(Payload::new(sample.payload()).to_vec())),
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
        self.bytes_publisher(key_expr(self.rollouts_key(actor))?)
    }

    /// Learner side: a subscriber on `llpm/<run>/rollouts/*` calling `on_msg` with (actor key
    /// suffix parsed as u32 if possible, payload).
    pub fn subscribe_rollouts<F: Fn(Option<u32>, Payload<'_>) + Send + Sync + 'static>(
        &self,
        on_msg: F,
    ) -> Result<Subscription, NetError> {
        let strip = format!("{}/{ROLLOUTS_CHUNK}/", self.prefix);
        self.subscribe(format!("{strip}*"), move |sample| {
            let actor = sample
                .key_expr()
                .as_str()
                .strip_prefix(strip.as_str())
                .and_then(|suffix| suffix.parse::<u32>().ok());
            on_msg(actor, Payload::new(sample.payload()))
        })
    }

    /// A publisher on `llpm/<run>/<rest>` (CongestionControl::Block), for channels other than
    /// weights and rollouts (the car's: run `car`, rest `<id>/status`).
    pub fn publisher(&self, rest: &str) -> Result<BytesPublisher, NetError> {
        self.bytes_publisher(key_expr(format!("{}/{rest}", self.prefix))?)
    }

    /// A publisher on `llpm/<run>/<rest>` with CongestionControl::Drop: a put never waits for
    /// a slow link or subscriber, the message is dropped instead. For a control loop's own
    /// outputs (a car's commands), which must never stall the loop.
    pub fn dropping_publisher(&self, rest: &str) -> Result<BytesPublisher, NetError> {
        let key = key_expr(format!("{}/{rest}", self.prefix))?;
        self.bytes_publisher_with(key, CongestionControl::Drop)
    }

    /// A subscriber on `llpm/<run>/<rest>` calling `on_msg` with each payload.
    pub fn subscribe_to<F: Fn(Payload<'_>) + Send + Sync + 'static>(
        &self,
        rest: &str,
        on_msg: F,
    ) -> Result<Subscription, NetError> {
        self.subscribe(format!("{}/{rest}", self.prefix), move |sample| {
            on_msg(Payload::new(sample.payload()))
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

    /// Whether the session reached a peer, for a message about something that did not come:
    /// `connected to N Zenoh peers`, or `no Zenoh peer connected` with the last failed attempt
    /// on one of its connect endpoints (recorded by a [`RefusalLayer`](super::refusals::RefusalLayer)
    /// when the process installed one), e.g. `could not connect to tls/10.0.0.2:7447: invalid
    /// peer certificate: BadSignature`.
    pub fn link_status(&self) -> String {
        match self.connected_peers() {
            0 => match super::refusals::last_connect_failure(&self.connect) {
                Some(refusal) => format!("no Zenoh peer connected; the last attempt: {refusal}"),
                None => "no Zenoh peer connected".to_owned(),
            },
            1 => "connected to 1 Zenoh peer".to_owned(),
            n => format!("connected to {n} Zenoh peers"),
        }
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

    /// A publisher on `key` with CongestionControl::Block.
    fn bytes_publisher(&self, key: KeyExpr<'static>) -> Result<BytesPublisher, NetError> {
        self.bytes_publisher_with(key, CongestionControl::Block)
    }

    fn bytes_publisher_with(
        &self,
        key: KeyExpr<'static>,
        congestion: CongestionControl,
    ) -> Result<BytesPublisher, NetError> {
        let publisher = declare_publisher(&self.session, &key, congestion)?;
        Ok(BytesPublisher::new(Port::new(
            publisher,
            key,
            &self.session,
        )))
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
            .map_err(NetError::declare("subscriber", &key))?;
        Ok(Subscription::new(Port::new(subscriber, key, &self.session)))
    }
}

/// `llpm/<run>`, after checking `run` is one plain key chunk.
fn run_prefix(run: &str) -> Result<String, NetError> {
    let bad = |reason: &str| NetError::KeyExpr {
        key: format!("{KEY_ROOT}/{run}"),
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
    let prefix = format!("{KEY_ROOT}/{run}");
    key_expr(prefix.clone())?;
    Ok(prefix)
}

fn key_expr(key: String) -> Result<KeyExpr<'static>, NetError> {
    KeyExpr::try_from(key.clone()).map_err(|e| NetError::KeyExpr {
        key,
        reason: e.to_string(),
    })
}

/// A publisher on `key` of `session` with `congestion` (Block or Drop).
pub(super) fn declare_publisher(
    session: &Session,
    key: &KeyExpr<'static>,
    congestion: CongestionControl,
) -> Result<zenoh::pubsub::Publisher<'static>, NetError> {
    session
        .declare_publisher(key.clone())
        .congestion_control(congestion)
        .wait()
        .map_err(NetError::declare("publisher", key))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn net_run_prefix() {
        assert_eq!(run_prefix("00ff").unwrap(), "llpm/00ff");
        for bad in ["", "a/b", "a*", "$x", "a?b", "a#"] {
            assert!(run_prefix(bad).is_err(), "{bad:?}");
        }
    }
}
