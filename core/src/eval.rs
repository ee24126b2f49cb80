//! `llpm eval`: mean/std task return and length of a policy over N seeded episodes.
//!
//! Episode `k` resets its env with `derive_seed(S, 1, k)`, the same starts as trajectory `k`
//! of `llpm expert --seed S`; the random policy of episode `k` draws from
//! `derive_seed(S, 2, k)`. The random and expert means are the 0 and 1 of the normalized
//! score; `configs/<env>.toml` records them in `[scores]`.
#![cfg(feature = "train")]

use anyhow::{bail, Result};
use clap::Args;
use std::path::Path;

use anyhow::Context;
use llpm_nn::Policy;
use llpm_sim::{Env, EnvSpec};
use serde::Serialize;

use crate::config::EnvArgs;
use crate::episodes::{
    reference_time_to_end, run_episodes, EpisodePolicy, EpisodeSummary, PolicyKind,
};
use crate::policy_info::PolicyInfo;
use crate::progress;

/// Evaluate a policy: mean/std task return and episode length over N seeded episodes.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// The policy: `random` (uniform actions), `expert` (the built-in controller), or a
    /// trained policy file (`policy.safetensors` of a run), which acts deterministically.
    #[arg(long, value_name = "random|expert|FILE")]
    policy: String,
    /// Number of episodes N.
    #[arg(long, short = 'n', default_value_t = 100)]
    episodes: usize,
    /// Run seed S (episode k resets with derive_seed(S, 1, k)).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    video: crate::video::VideoArgs,
}

/// What `llpm eval` measured: `--json` prints it as JSON, else [`EvalReport::table`].
#[derive(Debug, Serialize)]
pub struct EvalReport {
    env: String,
    policy: String,
    seed: u64,
    /// `(R − random) / (expert − random)` when the config has `[scores]`.
    normalized_score: Option<f64>,
    /// What a trained policy's file says of its inputs and outputs (`llpm.*` metadata).
    #[serde(skip_serializing_if = "Option::is_none")]
    policy_file: Option<PolicyInfo>,
    /// A trained continuous policy's log-std (its exploration noise when it was trained).
    #[serde(skip_serializing_if = "Option::is_none")]
    policy_log_std: Option<Vec<f32>>,
    #[serde(flatten)]
    scores: EpisodeSummary,
}

/// Loads a trained policy file and checks it fits the env.
pub fn load_policy(path: &Path, spec: &EnvSpec) -> Result<Policy> {
    Ok(load_policy_with_info(path, spec)?.0)
}

/// [`load_policy`], with what the file says of its inputs and outputs; warns when it names
/// other observations than the env's.
pub fn load_policy_with_info(path: &Path, spec: &EnvSpec) -> Result<(Policy, PolicyInfo)> {
    let (policy, file) =
        Policy::load(path).with_context(|| format!("loading policy file {path:?}"))?;
    let info = PolicyInfo::read(&file);
    if !info.obs_names.is_empty() && info.obs_names != spec.obs_names {
        tracing::warn!(
            "{path:?} was trained on observations ({}), env `{}` observes ({})",
            info.obs_names.join(", "),
            spec.name,
            spec.obs_names.join(", ")
        );
    }
    if policy.obs_dim() != spec.obs_dim() || policy.action.wire_dim() != spec.action_dim() {
        bail!(
            "{path:?}: the policy maps {} observations to {} action entries, env `{}` has {} and {}{}",
            policy.obs_dim(),
            policy.action.wire_dim(),
            spec.name,
            spec.obs_dim(),
            spec.action_dim(),
            file.metadata("llpm.env")
                .map_or_else(String::new, |e| format!(" (the policy was trained on `{e}`)"))
        );
    }
    Ok((policy, info))
}

/// Runs `llpm eval`.
///
/// # Errors
/// A bad env config or policy file, or no episodes asked for.
pub fn run(args: &EvalArgs) -> Result<EvalReport> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let (file, env) = args.env.build()?;
    let (trained, info) = match args.policy.as_str() {
        "random" | "expert" => (None, None),
        path => {
            let (policy, info) = load_policy_with_info(Path::new(path), env.spec())?;
            (Some(policy), Some(info))
        }
    };
    let policy = match (&trained, args.policy.as_str()) {
        (Some(p), _) => EpisodePolicy::Trained(p),
        (None, "random") => PolicyKind::Random.into(),
        (None, _) => PolicyKind::Expert.into(),
    };
    let bar = progress::bar(args.episodes as u64, "eval");
    let episodes = run_episodes(&env, policy, args.seed, args.episodes, false, || bar.inc(1))?;
    bar.finish_and_clear();
    crate::video::run(&args.video, &env, policy, args.seed)?;
    // The car's time to the end is compared with the expert's on the same starts.
    let reference = reference_time_to_end(&env, args.seed, args.episodes)?;
    let summary = EpisodeSummary::of(env.spec(), &episodes).with_reference(&episodes, reference);
    let normalized = file.scores.as_ref().map(|s| {
        (summary.task_return.mean - s.random_return) / (s.expert_return - s.random_return)
    });
    Ok(EvalReport {
        env: env.spec().name.clone(),
        policy: args.policy.clone(),
        seed: args.seed,
        normalized_score: normalized,
        policy_file: info,
        policy_log_std: trained
            .as_ref()
            .filter(|p| !p.log_std.is_empty())
            .map(|p| p.log_std.clone()),
        scores: summary,
    })
}

impl EvalReport {
    /// The report as the table `llpm eval` prints.
    pub fn table(&self) -> String {
        let r = self;
        let s = &r.scores;
        let mut out = format!(
            "env {}, policy {}, {} episodes, seed {}\n{:<8} {:>12} {:>12} {:>12} {:>12}\n",
            r.env, r.policy, s.episodes, r.seed, "", "mean", "std", "min", "max"
        );
        for (name, m) in [("return", s.task_return), ("length", s.length)] {
            out += &format!(
                "{name:<8} {:>12.4} {:>12.4} {:>12.4} {:>12.4}\n",
                m.mean, m.std, m.min, m.max
            );
        }
        out += &format!(
            "terminated {} ({}), truncated {}, successes {}/{}\n",
            s.terminated, s.termination_meaning, s.truncated, s.successes, s.episodes
        );
        if let Some(n) = r.normalized_score {
            out += &format!("normalized score {n:.4}\n");
        }
        if let Some(share) = s.action_beyond_box {
            out += &format!(
                "mean action outside the action box (clipped by the env) on {:.1}% of steps\n",
                100.0 * share
            );
        }
        if let Some(d) = &s.driving {
            let time = match (d.time_to_end_s, d.time_to_end_ratio) {
                (Some(t), Some(ratio)) => format!("{t:.1} s ({ratio:.3} of the expert's)"),
                (Some(t), None) => format!("{t:.1} s"),
                _ => "never reached".into(),
            };
            out += &format!(
                "driving: reached the end {}/{}, time to end {time}; mean |d_e| {:.4} m per metre driven, mean |theta_e| {:.4} rad; throttle sign changes {:.3}/s; at a limit: accel {:.1}%, steer {:.1}% of cycles\n",
                d.reached_end,
                d.drives,
                d.mean_abs_lateral_m,
                d.mean_abs_heading_rad,
                d.throttle_sign_changes_per_s,
                100.0 * d.accel_at_limit,
                100.0 * d.steer_at_limit,
            );
        }
        if let Some(info) = &r.policy_file {
            out += &info.describe();
        }
        out
    }
}
