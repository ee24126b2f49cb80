//! Benchmarks that print figures: PPO updates (`ppo`), whole trainings over 1 and 2 actor
//! processes (`scale`), and rollout transport between processes (`transport`).

pub mod ppo;
pub mod scale;
pub mod transport;
pub mod transport_child;
mod weights_auth;
