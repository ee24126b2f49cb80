//! llpm-learner: PPO on faer (GAE, clipped objective), batch assembly and weight publishing.
//! It also hosts the GAIfO discriminator update and writes checkpoints.
//! Never steps an environment; actors do.
#![warn(missing_docs)]

pub mod checkpoint;
mod config;
pub mod gae;
pub mod ppo;

pub use checkpoint::{
    load_checkpoint, save_checkpoint, Checkpoint, CheckpointError, DiscriminatorSpec,
};
pub use config::PpoConfig;
pub use gae::{gae_into, GaeInput};
pub use ppo::{Ppo, PpoState, PpoStats, UpdateStats};
