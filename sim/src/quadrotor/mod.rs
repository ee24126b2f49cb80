//! Quadrotor: 12-state rigid body with 4 rotor-speed inputs, hover task, LQR expert.

mod env;
mod lqr;
mod model;

pub use env::{Quadrotor, QuadrotorConfig};
pub use lqr::QuadrotorLqr;
pub use model::{QuadrotorParams, STATE_DIM};
