//! Checkpoints: the complete training state of a [`Ppo`](crate::Ppo) learner, optionally of
//! a GAIfO [`Discriminator`](llpm_proxy::Discriminator), and the caller's JSON metadata, in
//! one safetensors file, so that a run resumes bit-exactly: [`save_checkpoint`] then
//! [`load_checkpoint`] gives a learner whose next updates are those the saved one would have
//! made, to the bit.
//!
//! # File format
//! One safetensors file ([`llpm_nn::TensorFile`]), written atomically: to a temporary file in
//! the same directory, fsynced, then renamed over the final name, so that the final name holds
//! the old checkpoint or the new one, never a partial one. f32 state is stored as tensors (all 1-D,
//! but `ppo.obs_clip`, a scalar):
//!
//! | tensor | values |
//! |---|---|
//! | `ppo.actor.params` | actor network ([`llpm_nn::Mlp::params`] layout) |
//! | `ppo.log_std` | log-std of a continuous policy (empty for a discrete one) |
//! | `ppo.obs_clip` | clip of the normalised observations |
//! | `ppo.critic.params` | value network |
//! | `ppo.adam_actor.m`, `ppo.adam_actor.v` | Adam moments of the actor network |
//! | `ppo.adam_log_std.m`, `ppo.adam_log_std.v` | Adam moments of the log-std |
//! | `ppo.adam_critic.m`, `ppo.adam_critic.v` | Adam moments of the critic |
//! | `disc.params`, `disc.obs_mean`, `disc.obs_inv_std`, `disc.adam.m`, `disc.adam.v` | the discriminator, if saved ([`write_state`](llpm_proxy::Discriminator::write_state)) |
//!
//! Integers, the RNG positions and the f64 observation statistics are metadata strings (f64
//! values as the 16 hexadecimal digits of their bits, so they come back exact):
//! `llpm.kind = "checkpoint"`, `llpm.checkpoint.version`, `llpm.checkpoint.meta` (the
//! caller's JSON), `llpm.checkpoint.discriminator` (`true`/`false`),
//! `llpm.checkpoint.sha256` (over every tensor and every other metadata entry, so that
//! corruption is detected), `ppo.obs_dim`, `ppo.action` (`continuous:N` / `discrete:N`),
//! `ppo.hidden`, `ppo.config` (JSON, for reference), `ppo.updates`,
//! `ppo.adam_{actor,log_std,critic}.t`, `ppo.rng.{seed,stream,word_pos}`,
//! `ppo.obs_norm.{count,mean,m2,epsilon}`, and with a discriminator its `disc.*` entries
//! (with `[gaifo] update_every > 1` also `disc.iterations`, with `normalize_reward` also
//! `disc.reward_stats.{count,mean,m2,epsilon}`; without them a checkpoint is the bytes it
//! was before those keys existed, and such a checkpoint loads with 0 iterations and empty
//! reward statistics) and `disc.config` (JSON, for reference). The entries are written and read with
//! [`llpm_nn::StateWriter`] and [`llpm_nn::StateReader`].
//!
//! Not stored: the hyperparameters (the caller passes them again, so they may be changed on
//! resume, at the price of exactness), the learning rates set in the optimisers (each update
//! sets them from the config) and the expert data (passed again to restore a
//! discriminator).

mod error;
mod load;
mod save;
mod seal;
#[cfg(test)]
mod tests;

pub use error::CheckpointError;
pub use load::{load_checkpoint, Checkpoint, DiscriminatorSpec};
pub use save::save_checkpoint;

/// Version of the checkpoint layout; bump it whenever the layout changes.
pub const CHECKPOINT_VERSION: u32 = 1;

const KIND_KEY: &str = "llpm.kind";
const KIND: &str = "checkpoint";
const VERSION_KEY: &str = "llpm.checkpoint.version";
const META_KEY: &str = "llpm.checkpoint.meta";
const HAS_DISC_KEY: &str = "llpm.checkpoint.discriminator";
const CHECKSUM_KEY: &str = "llpm.checkpoint.sha256";
const PPO_PREFIX: &str = "ppo.";
const DISC_PREFIX: &str = "disc.";
