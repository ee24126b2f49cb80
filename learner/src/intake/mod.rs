//! The learner's intake: its side of the transport. The [`Collector`] reads rollout batches
//! from every medium, judges each ([`Admission`]), keeps the admissible ones waiting, takes an
//! iteration's batches by the take rule, asks the actors again when batches are short, and
//! publishes the signed weights ([`WeightsParts`]).

mod admission;
mod asks;
mod collector;
mod config;
mod counters;
mod error;
mod local_actors;
mod sizes;
mod take;
mod waiting;
mod weights_parts;

pub use admission::{Admission, Refusal, Verdict};
pub use collector::{Collector, Media};
pub use config::IntakeConfig;
pub use counters::Counters;
pub use error::{IntakeError, Interrupted, WeightsPartError};
pub use local_actors::{LocalActors, SlotChanges};
pub use sizes::remote_rollout_capacity;
pub use weights_parts::WeightsParts;
