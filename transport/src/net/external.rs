//! [`ExternalSession`]: a Zenoh session on another system's key expressions — ROS 2's
//! rmw_zenoh for the car's `ros2` vehicle backend — with what that system needs beyond bytes:
//! attachments on each message and liveliness tokens that announce the entities.
//!
//! Unlike a [`NetSession`](super::NetSession) nothing here is scoped to `llpm/<run>`: the
//! caller names every key. The session takes no `tls` table (llpm's certificates and access
//! rules are for llpm's own keys; the other system's router has its own), so it is meant for a
//! router on the same computer, over loopback.

use std::fmt;

use zenoh::bytes::ZBytes;
use zenoh::key_expr::KeyExpr;
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::{Session, Wait};

use super::config::{open_error, zenoh_config};
use super::session::declare_publisher;
use super::{NetError, Payload, Role, ZenohConfig};

/// A zenoh session whose keys are another system's.
pub struct ExternalSession {
    session: Session,
}

impl fmt::Debug for ExternalSession {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ExternalSession")
            .field("zid", &self.zid())
            .finish()
    }
}

impl ExternalSession {
    /// Opens a session with exactly the config's endpoints, checked as a
    /// [`NetSession`](super::NetSession)'s are (no gossip or multicast unless asked).
    /// `what` names the config table in errors and logs (e.g. `car.ros2.zenoh`).
    ///
    /// # Errors
    /// [`NetError::Config`] if the config has a `tls` table; otherwise as
    /// [`NetSession::open`](super::NetSession::open).
    pub fn open(config: &ZenohConfig, what: &str) -> Result<Self, NetError> {
        if config.tls.is_some() {
            return Err(NetError::Config {
                field: "tls".to_owned(),
                reason: format!(
                    "{what}: this link takes no tls table (llpm's certificates guard llpm's own \
                     keys); connect to the other system's router on this computer, over loopback"
                ),
            });
        }
        // Without `tls`, the role only names the session in logs: no access rules are made.
        let (mode, zconfig) = zenoh_config(config, Role::Router)?;
        if !(config.listen.is_empty() && config.connect.is_empty()) {
            tracing::debug!(
                listen = ?config.listen,
                connect = ?config.connect,
                "{what}: zenoh over plain TCP (keep it to loopback)"
            );
        }
        let session = zenoh::open(zconfig)
            .wait()
            .map_err(|e| open_error(config, mode, &e.to_string()))?;
        Ok(Self { session })
    }

    /// The session's zenoh id, as zenoh prints it (lower-case hex).
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// A publisher on `key` with congestion control `Drop`: a put never waits for a slow link
    /// or subscriber (a control loop's output).
    ///
    /// # Errors
    /// [`NetError::KeyExpr`] or [`NetError::Declare`].
    pub fn dropping_publisher(&self, key: &str) -> Result<ExternalPublisher, NetError> {
        let key = key_expr(key)?;
        let publisher = declare_publisher(&self.session, &key, CongestionControl::Drop)?;
        Ok(ExternalPublisher {
            publisher,
            key,
            _session: self.session.clone(),
        })
    }

    /// A subscriber on `key` calling `on_msg(payload, attachment)` for each message, on zenoh's
    /// thread (copy what is needed and return).
    ///
    /// # Errors
    /// [`NetError::KeyExpr`] or [`NetError::Declare`].
    pub fn subscribe<F>(&self, key: &str, on_msg: F) -> Result<ExternalSubscription, NetError>
    where
        F: Fn(Payload<'_>, Option<Payload<'_>>) + Send + Sync + 'static,
    {
        let key = key_expr(key)?;
        let subscriber = self
            .session
            .declare_subscriber(key.clone())
            .callback(move |sample| {
                on_msg(
                    Payload::new(sample.payload()),
                    sample.attachment().map(Payload::new),
                )
            })
            .wait()
            .map_err(NetError::declare("subscriber", &key))?;
        Ok(ExternalSubscription {
            _subscriber: subscriber,
            key,
            _session: self.session.clone(),
        })
    }

    /// Declares a liveliness token on `key`: others see it appear now and disappear when it is
    /// dropped, or when this process or its link dies.
    ///
    /// # Errors
    /// [`NetError::KeyExpr`] or [`NetError::Declare`].
    pub fn liveliness_token(&self, key: &str) -> Result<Liveliness, NetError> {
        let key = key_expr(key)?;
        let token = self
            .session
            .liveliness()
            .declare_token(key.clone())
            .wait()
            .map_err(NetError::declare("liveliness token", &key))?;
        Ok(Liveliness {
            _token: token,
            key,
            _session: self.session.clone(),
        })
    }
}

/// A publisher of [`ExternalSession::dropping_publisher`]; keeps the session open.
pub struct ExternalPublisher {
    publisher: Publisher<'static>,
    key: KeyExpr<'static>,
    _session: Session,
}

impl fmt::Debug for ExternalPublisher {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ExternalPublisher")
            .field("key", &self.key.as_str())
            .finish()
    }
}

impl ExternalPublisher {
    /// Publishes `payload` with `attachment` (each copied once into a zenoh buffer).
    ///
    /// # Errors
    /// [`NetError::Put`] if zenoh refuses it (a closed session).
    pub fn put(&self, payload: &[u8], attachment: &[u8]) -> Result<(), NetError> {
        self.publisher
            .put(ZBytes::from(payload))
            .attachment(ZBytes::from(attachment))
            .wait()
            .map_err(|e| NetError::Put {
                key: self.key.to_string(),
                reason: e.to_string(),
            })
    }

    /// The key expression published on.
    pub fn key(&self) -> &str {
        self.key.as_str()
    }
}

/// A subscriber of [`ExternalSession::subscribe`]; dropping it undeclares it.
pub struct ExternalSubscription {
    _subscriber: Subscriber<()>,
    key: KeyExpr<'static>,
    _session: Session,
}

impl fmt::Debug for ExternalSubscription {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ExternalSubscription")
            .field("key", &self.key.as_str())
            .finish()
    }
}

/// A liveliness token of [`ExternalSession::liveliness_token`]; dropping it withdraws it.
pub struct Liveliness {
    _token: LivelinessToken,
    key: KeyExpr<'static>,
    _session: Session,
}

impl fmt::Debug for Liveliness {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Liveliness")
            .field("key", &self.key.as_str())
            .finish()
    }
}

impl Liveliness {
    /// The token's key expression.
    pub fn key(&self) -> &str {
        self.key.as_str()
    }
}

fn key_expr(key: &str) -> Result<KeyExpr<'static>, NetError> {
    KeyExpr::try_from(key.to_owned()).map_err(|e| NetError::KeyExpr {
        key: key.to_owned(),
        reason: e.to_string(),
    })
}
