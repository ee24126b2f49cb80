//! Benchmarks that print figures: PPO updates (`ppo`), whole trainings over 1 and 2 actor
//! processes (`scale`), a fleet of remote actors behind a router (`fleet`), and rollout
//! transport between processes (`transport`).
#![cfg(feature = "train")]

mod fanout;
pub mod fleet;
pub mod ppo;
pub mod scale;
pub mod transport;
pub mod transport_child;
mod weights_auth;
