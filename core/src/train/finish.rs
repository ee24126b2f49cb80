//! Stage 4 of a training run: the policy file, its evaluation on the task reward, the plots
//! and `summary.json`.

use std::io::Write;

use anyhow::Result;
use llpm_proxy::{FitReport, RewardModel};
use llpm_sim::derive_seed;
use serde::Serialize;

use super::evaluate::{evaluate_policy, normalized_score};
use super::iterate::Trained;
use super::run_dir::{Prepared, RunDir};
use super::setup::{Plan, Setup};
use crate::config::{RunConfig, Scores};
use crate::episodes::{reference_time_to_end, EpisodeSummary};
use crate::files::write_atomic;
use crate::plots;
use crate::policy_info::PolicyInfo;
use llpm_learner::intake::Counters;

/// What a finished run reports (also `summary.json`).
#[derive(Debug, Clone, Serialize)]
pub struct TrainSummary {
    /// Env name.
    pub env: String,
    /// Method name.
    pub method: &'static str,
    /// Run seed.
    pub seed: u64,
    /// Expert trajectories used.
    pub trajectories: usize,
    /// Env steps trained.
    pub env_steps: usize,
    /// PPO iterations.
    pub iterations: usize,
    /// Wall-clock seconds of the training loop.
    pub train_seconds: f64,
    /// Wall-clock seconds of this `llpm train` from taking the run directory to writing the
    /// summary: expert, fit, training, evaluation, plots (a resumed run counts its last
    /// invocation only).
    pub wall_seconds: f64,
    /// The reference returns of the normalized score.
    pub scores: Scores,
    /// Final deterministic evaluation of the policy on the task reward.
    pub eval: EpisodeSummary,
    /// Normalized score of the evaluation's mean task return.
    pub normalized_score: f64,
    /// The proxy fit, for fitted methods.
    pub fit: Option<FitReport>,
    /// For fitted methods: whether the run trained on a fit the degeneracy check flagged
    /// (`proxy.gate`; the reason and the check's figures are in `fit`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fit_degenerate: Option<bool>,
    /// Which batches the iterations trained on: the collection scheme.
    pub collection: Collection,
    /// Counts and waiting time of the transport (zero for actor threads).
    pub transport: Counters,
    /// Where the training loop's wall time went, phase by phase.
    pub phases: super::PhaseTimes,
    /// The policies pushed to a car (`[push]`, `--push-to`) and its answers.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub pushes: Vec<super::PushRecord>,
}

/// The collection scheme of a run, as `summary.json` and the log say it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Collection {
    /// `[actors] take`.
    pub take: llpm_transport::schedule::Take,
    /// `[actors] max_lag`.
    pub max_lag: u64,
    /// Whether remote actors may join (a `[transport.zenoh]` table).
    pub remote_actors: bool,
}

impl Collection {
    /// The scheme of `config`.
    pub fn of(config: &RunConfig) -> Self {
        Self {
            take: config.actors.take,
            max_lag: config.actors.max_lag,
            remote_actors: config.transport.zenoh.is_some(),
        }
    }
}

impl std::fmt::Display for Collection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let take = match self.take {
            llpm_transport::schedule::Take::Fixed => "fixed",
            llpm_transport::schedule::Take::All => "all",
        };
        let lag = if self.max_lag == 0 {
            "synchronous".to_owned()
        } else {
            format!("batches up to {} versions old", self.max_lag)
        };
        let remote = if self.remote_actors {
            "remote actors may join"
        } else {
            "local actors only"
        };
        write!(
            f,
            "take = \"{take}\", max_lag = {} ({lag}; {remote})",
            self.max_lag
        )
    }
}

/// Saves and evaluates the trained policy, draws the plots and writes `summary.json`.
///
/// # Errors
/// If the policy or the summary cannot be written (a plot that cannot be drawn is a
/// warning).
pub fn finish(
    config: &RunConfig,
    dir: &RunDir,
    prepared: &Prepared,
    plan: Plan,
    setup: Setup,
    trained: Trained,
    started: std::time::Instant,
) -> Result<TrainSummary> {
    let Prepared { env, spec, dataset } = prepared;
    let method = config.train.method;
    let policy = setup.learner.policy();
    // What the policy's inputs and outputs mean, and the env it was trained on (whose
    // parameters `llpm push` tells a car).
    let mut metadata = PolicyInfo::of(spec, method.as_str()).metadata();
    metadata.push((
        "llpm.env_config".into(),
        serde_json::to_string(&config.env)?,
    ));
    let metadata: Vec<(&str, &str)> = metadata
        .iter()
        .map(|(k, v)| (k.as_str(), v.as_str()))
        .collect();
    policy.save(dir.join("policy.safetensors"), &metadata)?;
    let eval_seed = derive_seed(config.seed, llpm_sim::streams::EVAL_STREAM, 0);
    let episodes = evaluate_policy(env, policy, config.train.eval_episodes, eval_seed)?;
    let reference = reference_time_to_end(env, eval_seed, config.train.eval_episodes)?;
    let eval = EpisodeSummary::of(spec, &episodes).with_reference(&episodes, reference);
    let title = format!("{method} on {}, seed {}", spec.name, config.seed);
    if let Err(err) = plots::learning_curve(
        &dir.metrics(),
        &dir.join("plots/learning_curve.png"),
        &title,
    ) {
        tracing::warn!("no learning-curve plot: {err:#}");
    }
    if let RewardModel::Proxy(p) = setup.learner.reward() {
        let out = dir.join("plots/landscape.png");
        if let Err(err) = plots::landscape_of_env(&p.model, dataset, spec, &out) {
            tracing::warn!("no landscape plot: {err:#}");
        }
    }
    // The figures in TensorBoard too, at the last step.
    let mut tensorboard = trained.tensorboard;
    for name in ["landscape", "learning_curve"] {
        let png = dir.join(&format!("plots/{name}.png"));
        tensorboard.png_file(trained.env_steps as u64, &format!("plots/{name}"), &png);
    }
    tensorboard.finish();
    let summary = TrainSummary {
        env: spec.name.clone(),
        method: method.as_str(),
        seed: config.seed,
        trajectories: dataset.num_trajectories(),
        env_steps: trained.env_steps,
        iterations: plan.iterations,
        train_seconds: trained.train_seconds,
        wall_seconds: started.elapsed().as_secs_f64(),
        normalized_score: normalized_score(eval.task_return.mean, &setup.scores),
        scores: setup.scores,
        eval,
        fit_degenerate: setup.fit.as_ref().map(|f| f.degenerate.is_some()),
        fit: setup.fit,
        collection: Collection::of(config),
        transport: trained.counters,
        phases: trained.phases,
        pushes: trained.pushes,
    };
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomic(dir.summary(), |w| {
        w.write_all(json.as_bytes())?;
        w.write_all(b"\n")
    })?;
    Ok(summary)
}
