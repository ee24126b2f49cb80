//! llpm-learner: the learner's role — `Learner::step(batches) -> IterationStats` — with PPO on
//! faer (GAE, clipped objective) and the GAIfO discriminator update; and its checkpoints.
//! Never steps an environment; actors do.
#![warn(missing_docs)]

pub mod checkpoint;
mod config;
pub mod gae;
mod learner;
pub mod ppo;

pub use checkpoint::{
    load_checkpoint, save_checkpoint, Checkpoint, CheckpointError, DiscriminatorSpec,
};
pub use config::{PpoConfig, PpoConfigError, MAX_EPOCHS, MAX_MINIBATCH};
pub use gae::{gae_into, vtrace_into, GaeInput, Truncation};
pub use learner::{EpisodeStats, IterationStats, Learner, TerminalValue};
pub use ppo::{Ppo, PpoState, PpoStats, PpoTimes};
