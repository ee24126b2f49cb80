//! `llpm train`: expert data → reward model → PPO with in-process actor threads →
//! evaluation, writing everything a run leaves behind into its run directory.

mod evaluate;
mod metrics;
mod pipeline;
mod record;
mod reward_setup;

pub use pipeline::{checkpoint_path, train, Start, TrainSummary};
pub use reward_setup::{build_reward, ExpertSource};
