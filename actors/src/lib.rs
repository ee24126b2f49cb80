//! llpm-actors: the actor role. [`run_actor`] is the loop an actor process runs: it takes the
//! newest signed weights, steps vectorised envs with the policy ([`Actor`]), computes the proxy
//! reward locally and writes `RolloutBatch`es as its allowance grants. Never computes a gradient.
#![warn(missing_docs)]

mod actor;
mod actor_loop;
mod allowance;
mod config;
mod error;
mod from_weights;
#[cfg(test)]
mod robustness;
mod weights_inbox;

pub use actor::{Actor, ActorError, MAX_SCRATCH_VALUES};
pub use actor_loop::{run_actor, ActorReport, ActorSpec};
pub use allowance::Allowance;
pub use config::{
    ActorsConfig, ActorsConfigError, OnActorFailure, Take, MAX_ACTORS, MAX_ENVS_PER_ACTOR, MAX_LAG,
    MAX_ROLLOUT_BODY_BYTES, MAX_STEPS_PER_ENV,
};
pub use error::ActorLoopError;
pub use from_weights::{actor_seed, build_actor, read_models, ActorRunConfig};
pub use weights_inbox::{Taken, WeightsInbox};
