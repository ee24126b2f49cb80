//! Zenoh sessions: weights and rollouts between hosts.
//!
//! One [`NetSession`] per llpm process, scoped to a run: every key expression lives under
//! `llpm/<run>/`. The learner publishes weights on `llpm/<run>/weights` (and answers queries on
//! the same key with the latest weights it put, so late-joining actors catch up); remote actors
//! publish rollouts on `llpm/<run>/rollouts/<actor>` and the learner subscribes to
//! `llpm/<run>/rollouts/*`.
//!
//! With `[transport.zenoh] tls`, links are mutual TLS with certificates of one CA and each
//! session allows, by the other end's certificate common name, only what its [`Role`] needs
//! (zenoh access control, deny by default). Without it, links are plain TCP: anyone who
//! reaches an endpoint can join, and the session says so in a warning.
//!
//! Everything here uses zenoh's synchronous API (`zenoh::Wait`); callbacks run on zenoh's own
//! threads, so they should copy what they need (see [`Payload::copy_into`]) and return quickly.
//!
//! Delivery notes:
//! * all data is published with `CongestionControl::Block`: with zenoh's default (`Drop`),
//!   large fragmented messages are silently lost under back-pressure;
//! * zenoh only sends a put to subscribers it already knows of: a put made before the remote
//!   subscriber's declaration has arrived is dropped, not queued. Use
//!   [`BytesPublisher::wait_for_subscribers`] / [`WeightsPublisher::wait_for_subscribers`] when the
//!   first messages matter, and [`NetSession::fetch_weights`] for the latest weights.

mod acl;
mod actor_ids;
mod config;
mod error;
mod external;
mod payload;
mod ports;
pub mod refusals;
mod rollouts;
mod session;
mod tls;
mod weights;

pub use crate::inbox::InboxCapacity;
pub use acl::{actor_cn, Role, ACTOR_CN_PREFIX, CAR_CN_PREFIX, LEARNER_CN, OPERATOR_CN, ROUTER_CN};
pub use actor_ids::{ActorIds, ActorIdsError, DEFAULT_ACTOR_IDS, MAX_ACTOR_IDS};
pub use config::ZenohConfig;
pub use error::NetError;
pub use external::{ExternalPublisher, ExternalSession, ExternalSubscription, Liveliness};
pub use payload::Payload;
pub use ports::{BytesPublisher, Subscription};
pub use rollouts::{NetRolloutSource, NetRolloutWriter};
pub use session::NetSession;
pub use tls::TlsConfig;
pub use weights::{NetWeightsSource, WeightsPublisher};
