//! llpm-deploy: the robot-car runtime (`llpm car`) — it drives the car with the policy it
//! verified, swaps in signed live updates at a cycle boundary, stops on its watchdog, and
//! publishes telemetry and an MCAP log. Needs neither iceoryx2 nor the learner.
#![warn(missing_docs)]

pub mod cdr;
pub mod config;
pub mod control;
mod error;
pub mod log;
pub mod outbox;
pub mod policy_update;
mod rate;
pub mod read_log;
pub mod reading_gate;
pub mod runtime;
pub mod safety;
pub mod store;
mod summary;
pub mod vehicle;
mod verifier;
pub mod wire;

pub use config::{Backend, CarRuntimeConfig};
pub use control::{ControlMsg, ControlRejection, CONTROL_BYTES};
pub use error::{CarError, Rejection, WireError};
pub use policy_update::{
    encode_policy_update, CarDescriptor, PolicyCheck, VehicleParams, VersionRule,
};
pub use runtime::{CarRuntime, CarSetup, CarSummary};
pub use safety::StopReason;
pub use store::CarState;
pub use wire::{CarKeys, Command, Control, SensorReading};
