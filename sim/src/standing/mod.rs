//! Hopper and Walker2d standing tasks on the [`crate::physics`] engine (Gymnasium's
//! Hopper-v5 / Walker2d-v5 observation, action, control period and reset noise), and their
//! PD balance expert.

mod config;
mod env;
mod expert;
mod robot;

pub use config::StandingConfig;
pub use env::{Standing, FRAME_SKIP};
pub use expert::{BalanceGains, StandingExpert};
pub use robot::Robot;
