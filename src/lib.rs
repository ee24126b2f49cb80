//! llpm: learn stabilization controllers from expert state-only observations (LSO-LLPM).
//! The system as a library: run configuration, the training pipeline, the distributed
//! runtime, evaluation, reports and benchmarks; the `llpm` binary only parses and calls.

pub mod bench;
pub mod certs;
pub mod config;
pub mod episodes;
pub mod eval;
pub mod expert;
pub mod files;
pub mod fit;
pub mod progress;
pub mod report;
pub mod runtime;
pub mod sim_tools;
pub mod train;

pub use config::{Method, RunConfig};
pub use runtime::Interrupted;
