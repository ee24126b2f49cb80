//! llpm-sim: the simulators llpm trains on (Acrobot, car, quadrotor, Hopper, Walker).
//! Each implements [`Env`]: physics in f64, observations written as f32 into your buffer.
//! A leaf: knows nothing of networks, rewards or transport.
//!
//! Build an env by name from the `[env]` table with [`AnyEnv::from_config`] (or many with
//! [`VecEnv::from_config`]); [`AnyExpert::for_env`] gives its demonstrator. Every env declares
//! its [`EnvSpec`]: dims, action space, `dt_s`, goal observation `s*`, and what termination
//! means. [`render`] draws any env's state into an RGB picture.
#![warn(missing_docs)]

pub mod acrobot;
pub mod car;
pub mod physics;
pub mod quadrotor;
pub mod render;
pub mod standing;

mod any_env;
mod config;
mod env;
mod error;
mod obs_range;
mod rk4;
mod rng;
mod shipped;
mod spec;
mod vec_env;

pub use acrobot::{Acrobot, AcrobotExpert};
pub use any_env::{AnyEnv, AnyExpert};
pub use car::{Car, CarConfig, CarParamSet, PathName, StanleyExpert};
pub use config::{EnvConfig, EnvName};
pub use env::{Env, Expert};
pub use error::{ActionError, ConfigError, StateError, VecEnvError};
pub use obs_range::obs_ranges;
pub use quadrotor::{Quadrotor, QuadrotorConfig, QuadrotorLqr};
pub use rng::{derive_seed, env_rng, standard_normal, streams, ENV_STREAM};
pub use shipped::shipped_config;
pub use spec::{ActionScaling, ActionSpace, EnvSpec, StepInfo, TerminationMeaning};
pub use standing::{BalanceGains, Robot, Standing, StandingConfig, StandingExpert};
pub use vec_env::{EpisodeStats, VecEnv, VecStepOut};
