//! Configuration: TOML files (or the configs shipped in the binary) patched by `--set`, then
//! deserialized into typed structs that reject unknown keys and validate themselves.

mod env_args;
mod load;
mod run;
mod shipped;

pub use env_args::{EnvArgs, EnvFile, Scores};
pub use load::{load, load_str};
pub use run::{method_value_parser, Method, RunConfig, TrainConfig, TransportConfig};
pub use shipped::{load_run_config, shipped_config};
