//! The runtime's wiring: the learner's media and local actors ([`start_collector`]: `llpm actor`
//! processes under a [`Supervisor`] or actor threads), the actor process around the actor
//! loop, run ids, signing keys and the Zenoh router.

pub mod actor_process;
mod ids;
pub mod keys;
mod local_actors;
pub mod router;
mod start;
mod supervisor;

#[cfg(feature = "train")]
pub use ids::{new_run_id, parse_run_key, run_key};
#[cfg(feature = "train")]
pub use local_actors::{ActorThreads, ProcessActors};
#[cfg(feature = "train")]
pub use start::{actor_config_toml, batch_layout, intake_config, obs_range, start_collector};
#[cfg(feature = "train")]
pub use supervisor::Supervisor;
