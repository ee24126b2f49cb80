//! Car path tracking: kinematic bicycle, cubic-spline target paths, Stanley expert.

mod config;
mod env;
mod expert;
mod paths;
mod quality;
mod spline;
pub mod state_log;
mod tracking;

pub use config::{CarConfig, CarParamSet, CarParams, MAX_DELAY_STEPS};
pub use env::Car;
pub use expert::StanleyExpert;
pub use paths::PathName;
pub use quality::{DrivingFigures, DrivingQuality, DrivingSummary, THROTTLE_DEADBAND};
pub use spline::{wrap_angle, CubicSpline1D, CubicSpline2D, Projection, SampledPath};
pub use tracking::PathTracker;
