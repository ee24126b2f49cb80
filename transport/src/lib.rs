//! llpm-transport: the wire types, the [`roles`] that carry them (rollout writer and source, weights
//! sink and source) over iceoryx2 on one host, Zenoh across hosts or in-process, and MCAP records.
//! A leaf: knows nothing of environments, networks or rewards.
#![warn(missing_docs)]

mod error;
mod inbox;
pub mod inproc;
pub mod net;
pub mod record;
pub mod roles;
pub mod rollout;
pub mod schedule;
#[cfg(feature = "shm")]
pub mod shm;
pub mod signing;
pub mod weights;
mod wire;

pub use error::{SendError, TransportError, WireError};
pub use rollout::{
    decode_rollout, encode_rollout, RolloutBatch, RolloutBatchMut, RolloutExpect, RolloutHeader,
    RolloutLayout, EPISODE_RECORD,
};
pub use weights::{WeightsHeader, WeightsKind, WeightsMsg};
