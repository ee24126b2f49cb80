//! The distributed runtime: the learner's collection of batches from its actors (processes
//! over iceoryx2 or threads over the in-process transport, remote actors over Zenoh), their
//! supervision, batch admission, and the actor loop that every actor runs.

mod actor_loop;
pub mod actor_process;
mod admission;
mod collector;
mod counters;
pub mod cpu;
mod ids;
pub mod keys;
mod local_actors;
pub mod router;
mod supervisor;
pub mod weights_codec;
mod weights_inbox;

pub use actor_loop::{run_actor, ActorReport, ActorSpec};
pub use admission::{Admission, Refusal, Verdict};
pub use collector::{Collector, Interrupted};
pub use counters::Counters;
pub use ids::{actor_seed, new_run_id, parse_run_key, run_key};
pub use local_actors::{ActorThreads, LocalActors};
pub use supervisor::{SlotChanges, Supervisor};
pub use weights_codec::WeightsParts;
pub use weights_inbox::{Taken, WeightsInbox};
