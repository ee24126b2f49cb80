//! llpm-learner: the learner role — its intake ([`intake::Collector`]: admission, the take rule,
//! waiting batches, signed weights out) and `Learner::step(batches) -> IterationStats` with PPO
//! on faer and the GAIfO discriminator update; and its checkpoints. Never steps an env.
#![warn(missing_docs)]

pub mod checkpoint;
mod config;
pub mod gae;
pub mod intake;
mod learner;
pub mod ppo;
pub mod process_stats;

pub use checkpoint::{
    load_checkpoint, save_checkpoint, Checkpoint, CheckpointError, DiscriminatorSpec,
};
pub use config::{PpoConfig, PpoConfigError, MAX_EPOCHS, MAX_MINIBATCH};
pub use gae::{gae_into, vtrace_into, GaeInput, Truncation};
pub use learner::{EpisodeStats, IterationStats, Learner, TerminalValue};
pub use ppo::{Ppo, PpoState, PpoStats, PpoTimes};
