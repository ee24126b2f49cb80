//! Quadrotor: 12-state rigid body with 4 rotor-speed inputs, hover task, LQR expert.

mod config;
mod env;
mod lqr;
mod model;

pub use config::QuadrotorConfig;
pub use env::Quadrotor;
pub use lqr::QuadrotorLqr;
pub use model::{QuadrotorParams, STATE_DIM};
