//! llpm-core: the product's wiring — the run configuration, the training pipeline (expert →
//! fit → actors and learner → evaluation), the supervisor of actor processes, the car glue,
//! and the training's own plots. The `llpm` binary parses arguments and calls into it.

pub mod bench;
pub mod car;
pub mod certs;
pub mod config;
pub mod episodes;
pub mod eval;
pub mod expert;
pub mod files;
pub mod fit;
pub mod live_view;
pub mod plots;
pub mod policy_info;
pub mod progress;
pub mod runtime;
pub mod sim_tools;
#[cfg(feature = "train")]
pub mod tensorboard;
pub mod train;
pub mod video;

#[cfg(feature = "train")]
pub use config::{Method, RunConfig};
#[cfg(feature = "train")]
pub use llpm_learner::intake::Interrupted;
