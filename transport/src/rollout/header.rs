//! [`RolloutHeader`]: the fixed-size `#[repr(C)]` header in front of a rollout body, and its
//! little-endian encoding for Zenoh.

#[cfg(feature = "shm")]
use iceoryx2::prelude::ZeroCopySend;

use super::RolloutLayout;
use crate::wire::{Reader, Writer};
use crate::WireError;

/// Magic number of a rollout header: `"LLRB"` read as a little-endian `u32`.
pub const ROLLOUT_MAGIC: u32 = u32::from_le_bytes(*b"LLRB");
/// Format version of the rollout layout; bump it whenever the layout changes.
pub const ROLLOUT_FORMAT_VERSION: u32 = 2;

/// The message kind rollout errors name.
pub(super) const MESSAGE: &str = "RolloutBatch";

/// The fixed-size header in front of a rollout body.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "shm",
    derive(ZeroCopySend),
    type_name("llpm::RolloutHeader")
)]
pub struct RolloutHeader {
    /// [`ROLLOUT_MAGIC`].
    pub magic: u32,
    /// [`ROLLOUT_FORMAT_VERSION`].
    pub format_version: u32,
    /// The training run this batch belongs to.
    pub run_id: u64,
    /// The policy weights version the actions were sampled with.
    pub policy_version: u64,
    /// Sequence number of this batch among the actor's batches (starts at 0).
    pub batch_seq: u64,
    /// The actor that collected the batch.
    pub actor_id: u32,
    /// `T`: steps per env.
    pub steps: u32,
    /// `E`: envs.
    pub envs: u32,
    /// Observation width.
    pub obs_dim: u32,
    /// Action width (1 for a discrete action index).
    pub act_dim: u32,
    /// Number of finished-episode records used in the body (at most `T·E`).
    pub episode_count: u32,
    /// How many times the actor's slot was restarted before this process (0 at first).
    pub incarnation: u32,
    /// Zero.
    pub reserved: u32,
}

/// Bytes of an encoded [`RolloutHeader`].
pub const ROLLOUT_HEADER_BYTES: usize = 4 + 4 + 8 + 8 + 8 + 4 * 8;

impl RolloutHeader {
    /// A header for a batch of `layout`'s shape, with no finished episodes yet.
    pub fn new(run_id: u64, actor_id: u32, policy_version: u64, layout: RolloutLayout) -> Self {
        Self {
            magic: ROLLOUT_MAGIC,
            format_version: ROLLOUT_FORMAT_VERSION,
            run_id,
            policy_version,
            batch_seq: 0,
            actor_id,
            steps: layout.steps as u32,
            envs: layout.envs as u32,
            obs_dim: layout.obs_dim as u32,
            act_dim: layout.act_dim as u32,
            episode_count: 0,
            incarnation: 0,
            reserved: 0,
        }
    }

    /// Little-endian encoding, for Zenoh.
    pub fn to_bytes(&self) -> [u8; ROLLOUT_HEADER_BYTES] {
        let mut out = [0u8; ROLLOUT_HEADER_BYTES];
        let mut w = Writer(&mut out, 0);
        w.u32(self.magic);
        w.u32(self.format_version);
        w.u64(self.run_id);
        w.u64(self.policy_version);
        w.u64(self.batch_seq);
        for v in [
            self.actor_id,
            self.steps,
            self.envs,
            self.obs_dim,
            self.act_dim,
            self.episode_count,
            self.incarnation,
            self.reserved,
        ] {
            w.u32(v);
        }
        out
    }

    /// Decodes [`Self::to_bytes`].
    ///
    /// # Errors
    /// [`WireError::Size`] if `bytes` is shorter than a header.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Reader::header(bytes, ROLLOUT_HEADER_BYTES, MESSAGE)?;
        Ok(Self {
            magic: r.u32(),
            format_version: r.u32(),
            run_id: r.u64(),
            policy_version: r.u64(),
            batch_seq: r.u64(),
            actor_id: r.u32(),
            steps: r.u32(),
            envs: r.u32(),
            obs_dim: r.u32(),
            act_dim: r.u32(),
            episode_count: r.u32(),
            incarnation: r.u32(),
            reserved: r.u32(),
        })
    }

    /// The body layout the header describes.
    pub fn layout(&self) -> RolloutLayout {
        RolloutLayout {
            steps: self.steps as usize,
            envs: self.envs as usize,
            obs_dim: self.obs_dim as usize,
            act_dim: self.act_dim as usize,
        }
    }
}
