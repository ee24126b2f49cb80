//! The distributed runtime: the learner's collection of batches from its actors (processes
//! over iceoryx2 or threads over the in-process transport, remote actors over Zenoh), their
//! supervision, batch admission, and the actor loop that every actor runs.

#[cfg(feature = "train")]
mod actor_loop;
#[cfg(feature = "train")]
pub mod actor_process;
#[cfg(feature = "train")]
mod admission;
#[cfg(feature = "train")]
mod allowance;
#[cfg(feature = "train")]
mod asks;
#[cfg(feature = "train")]
mod collector;
#[cfg(feature = "train")]
mod counters;
#[cfg(feature = "train")]
pub mod cpu;
#[cfg(feature = "train")]
mod ids;
pub mod keys;
#[cfg(feature = "train")]
mod local_actors;
pub mod router;
#[cfg(feature = "train")]
mod sizes;
#[cfg(feature = "train")]
mod supervisor;
#[cfg(feature = "train")]
mod take;
#[cfg(feature = "train")]
mod waiting;
#[cfg(feature = "train")]
pub mod weights_codec;
#[cfg(feature = "train")]
mod weights_inbox;

#[cfg(feature = "train")]
pub use actor_loop::{run_actor, ActorReport, ActorSpec};
#[cfg(feature = "train")]
pub use admission::{Admission, Refusal, Verdict};
#[cfg(feature = "train")]
pub use collector::{Collector, Interrupted};
#[cfg(feature = "train")]
pub use counters::Counters;
#[cfg(feature = "train")]
pub use ids::{actor_seed, new_run_id, parse_run_key, run_key};
#[cfg(feature = "train")]
pub use local_actors::{ActorThreads, LocalActors};
#[cfg(feature = "train")]
pub use supervisor::{SlotChanges, Supervisor};
#[cfg(feature = "train")]
pub use weights_codec::WeightsParts;
#[cfg(feature = "train")]
pub use weights_inbox::{Taken, WeightsInbox};
