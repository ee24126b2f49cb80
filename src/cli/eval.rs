//! `llpm eval`: mean/std task return and length of a policy over N seeded episodes.
//!
//! Episode `k` resets its env with `derive_seed(S, 1, k)`, the same starts as trajectory `k`
//! of `llpm expert --seed S`; the random policy of episode `k` draws from
//! `derive_seed(S, 2, k)`. The random and expert means are the 0 and 1 of the normalized
//! score; `configs/<env>.toml` records them in `[scores]`.

use anyhow::{bail, Result};
use clap::Args;
use llpm_sim::Env;
use serde::Serialize;

use super::env_args::EnvArgs;
use super::episode::{run_episodes, EpisodeSummary, PolicyKind};
use crate::progress;

/// Evaluate a policy: mean/std task return and episode length over N seeded episodes.
#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    env: EnvArgs,
    /// The policy: `random` (uniform actions) or `expert` (the built-in controller).
    /// Trained policy files come with the training pipeline.
    #[arg(long, value_enum)]
    policy: PolicyKind,
    /// Number of episodes N.
    #[arg(long, short = 'n', default_value_t = 100)]
    episodes: usize,
    /// Run seed S (episode k resets with derive_seed(S, 1, k)).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// The report `--json` prints.
#[derive(Debug, Serialize)]
struct Report {
    env: String,
    policy: PolicyKind,
    seed: u64,
    #[serde(flatten)]
    scores: EpisodeSummary,
}

/// Runs `llpm eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let (_, env) = args.env.build()?;
    let bar = progress::bar(args.episodes as u64, "eval");
    let episodes = run_episodes(&env, args.policy, args.seed, args.episodes, false, || {
        bar.inc(1)
    })?;
    bar.finish_and_clear();
    let report = Report {
        env: env.spec().name.clone(),
        policy: args.policy,
        seed: args.seed,
        scores: EpisodeSummary::of(env.spec(), &episodes),
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", table(&report));
    }
    Ok(())
}

fn table(r: &Report) -> String {
    let s = &r.scores;
    let mut out = format!(
        "env {}, policy {}, {} episodes, seed {}\n{:<8} {:>12} {:>12} {:>12} {:>12}\n",
        r.env,
        r.policy.as_str(),
        s.episodes,
        r.seed,
        "",
        "mean",
        "std",
        "min",
        "max"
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
    out
}
