//! `RolloutBatch`: `T` steps of `E` envs from one actor, as one `#[repr(C)]` header and one
//! flat `f32` body in structure-of-arrays order (see [`RolloutLayout`]).
//!
//! The same layout travels over iceoryx2 (header as the user header, body as the loaned
//! `[f32]` slice) and over Zenoh (header bytes, then body bytes, little-endian).

mod batch;
mod encoding;
#[cfg(test)]
mod fixtures;
mod header;
mod layout;

pub use batch::{RolloutBatch, RolloutExpect};
pub use encoding::{decode_rollout, encode_rollout};
pub use header::{RolloutHeader, ROLLOUT_FORMAT_VERSION, ROLLOUT_HEADER_BYTES, ROLLOUT_MAGIC};
pub use layout::{RolloutBatchMut, RolloutLayout, EPISODE_RECORD};
