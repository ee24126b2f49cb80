//! Evaluating a trained policy on the task reward, and the normalized score.

use anyhow::Result;
use llpm_nn::Policy;
use llpm_sim::AnyEnv;

use crate::config::Scores;
use crate::episodes::{run_episodes, Episode, EpisodePolicy, EpisodeSummary, PolicyKind};

/// Runs `episodes` deterministic episodes of `policy` (seeded from `seed` as `llpm eval`).
pub fn evaluate_policy(
    env: &AnyEnv,
    policy: &Policy,
    episodes: usize,
    seed: u64,
) -> Result<Vec<Episode>> {
    run_episodes(
        env,
        EpisodePolicy::Trained(policy),
        seed,
        episodes,
        false,
        || {},
    )
}

/// `(R − random) / (expert − random)`.
pub fn normalized_score(task_return: f64, scores: &Scores) -> f64 {
    (task_return - scores.random_return) / (scores.expert_return - scores.random_return)
}

/// Measures the random and expert returns when the config has no `[scores]`.
pub fn reference_scores(env: &AnyEnv, episodes: usize, seed: u64) -> Result<Scores> {
    let mean = |kind: PolicyKind| -> Result<f64> {
        let eps = run_episodes(env, kind.into(), seed, episodes, false, || {})?;
        Ok(EpisodeSummary::of(llpm_sim::Env::spec(env), &eps)
            .task_return
            .mean)
    };
    Ok(Scores {
        random_return: mean(PolicyKind::Random)?,
        expert_return: mean(PolicyKind::Expert)?,
        episodes,
        seed,
    })
}
