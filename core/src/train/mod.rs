//! `llpm train`, in stages that read top to bottom: the run directory and the expert data
//! ([`run_dir`]), the reward model and the learner ([`setup`]), the iterations over the
//! actors ([`iterate`]), and the policy, its evaluation and the summary ([`finish`]).
#![cfg(feature = "train")]

mod checkpoint;
mod evaluate;
mod finish;
mod iterate;
pub use iterate::FAULT_SLOW_UPDATE_ENV;
mod metrics;
mod phases;
mod progress_log;
mod push;
mod record;
mod run_dir;
mod setup;

pub use evaluate::{evaluate_policy, normalized_score, reference_scores};
pub use finish::{Collection, TrainSummary};
pub use metrics::{MetricsCsv, MetricsRow};
pub use phases::PhaseTimes;
pub use push::{CarPusher, PushRecord};
pub use run_dir::{
    checkpoint_path, ExpertSource, RunDir, RunDirBusy, RunDirFinished, RunLock, Start,
    BUSY_EXIT_CODE,
};
pub use setup::{build_reward, Plan};

use std::path::Path;

use anyhow::Result;

use crate::config::RunConfig;

/// Runs a whole training run into `run_dir` (created if needed), or resumes it.
///
/// # Errors
/// Bad configuration, unreadable expert data, a degenerate proxy fit, or I/O failures, each
/// with the file or table named; [`crate::Interrupted`] after SIGINT/SIGTERM (a checkpoint
/// was written first).
pub fn train(config: &RunConfig, start: &Start, run_dir: &Path) -> Result<TrainSummary> {
    let started = std::time::Instant::now();
    let dir = RunDir::new(run_dir);
    let _lock = dir.lock()?;
    let prepared = run_dir::prepare(config, start, &dir)?;
    tracing::info!("collection scheme: {}", finish::Collection::of(config));
    let mut setup = setup::setup(config, start, &dir, &prepared)?;
    let plan = Plan::of(config);
    let trained = iterate::iterate(
        config,
        &dir,
        plan,
        &mut setup,
        &prepared.env,
        &prepared.spec,
    )?;
    finish::finish(config, &dir, &prepared, plan, setup, trained, started)
}
