//! llpm-actors: the actor loop that steps vectorised environments with the current policy.
//! It samples actions, computes the proxy reward locally and writes `RolloutBatch`es.
//! Never computes a gradient; the learner does.
#![warn(missing_docs)]

mod actor;
mod config;

pub use actor::{Actor, ActorError};
pub use config::{ActorsConfig, ActorsConfigError};
