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
//! * all data is published with `CongestionControl::Block`: with zenoh's default (`Drop`),
//!   large fragmented messages are silently lost under back-pressure;
//! * zenoh only sends a put to subscribers it already knows of: a put made before the remote
//!   subscriber's declaration has arrived is dropped, not queued. Use
//!   [`BytesPublisher::wait_for_subscribers`] / [`WeightsPublisher::wait_for_subscribers`] when the
//!   first messages matter, and [`NetSession::fetch_weights`] for the latest weights.

mod config;
mod error;
mod payload;
mod ports;
mod rollouts;
mod session;
mod weights;

pub use crate::inbox::InboxCapacity;
pub use config::ZenohConfig;
pub use error::NetError;
pub use payload::Payload;
pub use ports::{BytesPublisher, Subscription};
pub use rollouts::{NetRolloutSource, NetRolloutWriter};
pub use session::NetSession;
pub use weights::{NetWeightsSource, WeightsPublisher};
