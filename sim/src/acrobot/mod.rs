//! Acrobot: Gymnasium's Acrobot-v1 and an energy-based swing-up expert.

mod env;
mod expert;

pub use env::{Acrobot, AVAIL_TORQUE, DT_S, MAX_EPISODE_STEPS, MAX_VEL_1, MAX_VEL_2};
pub use expert::AcrobotExpert;
