//! The distributed runtime: the learner's view of its actors (threads or `llpm actor`
//! processes over iceoryx2, remote actors over Zenoh), their supervision, and the actor
//! process itself.

pub mod actor_process;
mod admission;
pub mod collect;
mod counters;
pub mod cpu;
mod ids;
pub mod router;
pub mod supervisor;
pub mod weights_codec;

pub use admission::{Admission, Refusal, Verdict};
pub use collect::{Collector, Interrupted};
pub use counters::Counters;
pub use ids::{actor_seed, new_run_id, parse_run_key, run_key};
pub use weights_codec::WeightsParts;
