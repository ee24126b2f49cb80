//! `RolloutBatch`: `T` steps of `E` envs from one actor, as one `#[repr(C)]` header and one
//! flat `f32` body in structure-of-arrays order (see [`RolloutLayout`]).
//!
//! The same layout travels over iceoryx2 (header as the user header, body as the loaned
//! `[f32]` slice) and over Zenoh (header bytes, then body bytes, little-endian).
//!
//! Every byte of a received rollout is hostile until [`RolloutBatch::parse`] has accepted it:
//! sizes are derived with checked arithmetic and held to the [`limits`] (`T ≤ 2^20`,
//! `E ≤ 2^16`, dims `≤ 2^12`, a body of at most 256 MiB) before anything is allocated or
//! sliced, the batch must have the run's exact shape ([`RolloutExpect`]), and every value is
//! checked against its bound in one pass (observations and rewards `|x| ≤ 1e9`,
//! log-probabilities in `[−1e6, 1e3]`, discrete actions integers in `0..n`, flags 0 or 1,
//! episode records bounded, one per ended episode). [`decode_rollout`] checks the header's
//! sizes and the message length before it allocates the body. No input reaches a panic.

mod batch;
mod encoding;
#[cfg(test)]
mod fixtures;
mod header;
mod layout;
pub mod limits;
mod values;

pub use batch::{RolloutBatch, RolloutExpect};
pub use encoding::{decode_rollout, encode_rollout};
pub use header::{RolloutHeader, ROLLOUT_FORMAT_VERSION, ROLLOUT_HEADER_BYTES, ROLLOUT_MAGIC};
pub use layout::{RolloutBatchMut, RolloutLayout, EPISODE_RECORD};
