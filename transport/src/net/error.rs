//! Errors of the Zenoh layer.

use zenoh::key_expr::KeyExpr;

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
    /// A plain `tcp/` endpoint beyond loopback without `insecure`: refused before any traffic.
    #[error(
        "zenoh: refusing the plain tcp/ endpoint {endpoint:?} in transport.zenoh.{field}: it \
         is not loopback (127.0.0.0/8, ::1, localhost), and plain TCP is unauthenticated and \
         unencrypted, so anyone who reaches it joins the run; use tls/ with the certificates \
         of `llpm certs` (transport.zenoh.tls, --tls-dir), or pass --insecure \
         ([transport] insecure = true; a car's [car.zenoh] insecure = true) to accept it"
    )]
    Insecure {
        /// `listen` or `connect`.
        field: &'static str,
        /// The endpoint as written in the config.
        endpoint: String,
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
    /// No subscriber matched a publisher within the wait (a put would have been lost).
    #[error("zenoh: no subscriber on {key} within {waited:?}: is the learner of this run up and reachable?")]
    NoSubscriber {
        /// The publisher's key expression.
        key: String,
        /// How long it was waited for.
        waited: std::time::Duration,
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

impl NetError {
    /// The error of declaring a `what` (`publisher`, `subscriber` or `queryable`) on `key`.
    pub(super) fn declare(
        what: &'static str,
        key: &KeyExpr<'_>,
    ) -> impl FnOnce(zenoh::Error) -> Self {
        let key = key.to_string();
        move |e| NetError::Declare {
            what,
            key,
            reason: e.to_string(),
        }
    }
}
