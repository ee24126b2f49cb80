//! Configuration: TOML files (or the configs shipped in the binary) patched by `--set`, then
//! deserialized into typed structs that reject unknown keys and validate themselves.

#[cfg(feature = "train")]
mod env_args;
mod load;
#[cfg(feature = "train")]
mod run;
#[cfg(feature = "train")]
mod shipped;

#[cfg(feature = "train")]
pub use env_args::{EnvArgs, EnvFile, Scores};
pub use load::{load, load_str};
#[cfg(feature = "train")]
pub use run::{
    method_value_parser, Method, PushConfig, RunConfig, TerminalTreatment, TrainConfig,
    TransportConfig,
};
#[cfg(feature = "train")]
pub use shipped::{load_run_config, shipped_config};
