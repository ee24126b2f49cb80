//! llpm-deploy: the robot-car runtime (`llpm car`) — it drives the car with the policy it
//! verified, swaps in signed live updates at a cycle boundary, stops on its watchdog, and
//! publishes telemetry and an MCAP log. Needs neither iceoryx2 nor the learner.
#![warn(missing_docs)]

pub mod config;
mod error;
pub mod log;
pub mod policy_update;
pub mod read_log;
pub mod runtime;
pub mod safety;
pub mod store;
mod summary;
pub mod vehicle;
mod verifier;
pub mod wire;

pub use config::{Backend, CarRuntimeConfig};
pub use error::{CarError, Rejection, WireError};
pub use policy_update::{encode_policy_update, CarDescriptor, PolicyCheck, VehicleParams};
pub use runtime::{CarRuntime, CarSetup, CarSummary};
pub use safety::StopReason;
pub use wire::{CarKeys, Command, Control, SensorReading};
