//! llpm: learn stabilization controllers from expert state-only observations (LSO-LLPM).
//! The system as a library: run configuration, the training pipeline, the distributed
//! runtime, evaluation, reports and benchmarks; the `llpm` binary only parses and calls.

#[cfg(feature = "train")]
pub mod bench;
pub mod car;
#[cfg(feature = "train")]
pub mod car_paths;
#[cfg(feature = "train")]
pub mod certify;
pub mod certs;
pub mod config;
#[cfg(feature = "train")]
pub mod episodes;
#[cfg(feature = "train")]
pub mod eval;
#[cfg(feature = "train")]
pub mod experiment;
#[cfg(feature = "train")]
pub mod expert;
pub mod files;
#[cfg(feature = "train")]
pub mod fit;
pub mod live_view;
pub mod policy_info;
#[cfg(feature = "train")]
pub mod progress;
#[cfg(feature = "train")]
pub mod report;
pub mod runtime;
#[cfg(feature = "train")]
pub mod sim_tools;
#[cfg(feature = "train")]
pub mod train;

#[cfg(feature = "train")]
pub use config::{Method, RunConfig};
#[cfg(feature = "train")]
pub use runtime::Interrupted;
