//! llpm-actors: the actor loop that steps vectorised environments with the current policy.
//! It samples actions, computes the proxy reward locally and writes `RolloutBatch`es.
//! Never computes a gradient; the learner does.
#![warn(missing_docs)]

mod actor;
mod config;
#[cfg(test)]
mod robustness;

pub use actor::{Actor, ActorError, MAX_SCRATCH_VALUES};
pub use config::{
    ActorsConfig, ActorsConfigError, OnActorFailure, Take, MAX_ACTORS, MAX_ENVS_PER_ACTOR, MAX_LAG,
    MAX_ROLLOUT_BODY_BYTES, MAX_STEPS_PER_ENV,
};
