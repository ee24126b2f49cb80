//! iceoryx2 services of one run on one host: rollouts (many actors → the learner) and weights
//! (the learner → every actor, history 1), each paired with an event service for wake-ups.
//!
//! Service names carry the run: `llpm/<run>/rollouts`, `…/rollouts-ready`, `…/weights`,
//! `…/weights-ready`, so two runs (or two tests) on one host never meet. Rollouts are never
//! dropped silently: safe overflow is off and a publisher whose subscriber buffer is full
//! waits (`RetryUntilDelivered`) until the learner takes a sample.
//!
//! Memory: each rollout publisher preallocates its data segment for `max_loans + buffer` samples of
//! one batch size, in `/dev/shm` (about 28 MB for a 1 MiB batch with the sizes used here).

mod error;
mod node;
mod rollouts;
mod weights;

pub use crate::error::SendError;
pub use error::ShmError;
pub use node::{cleanup_dead_nodes, list_nodes, Cleanup, RunServices, ServiceSizes, ShmNode};
pub use rollouts::{RolloutReceiver, RolloutSample, RolloutSender};
pub use weights::{WeightsReceiver, WeightsSender};
