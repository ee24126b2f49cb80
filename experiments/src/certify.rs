//! `llpm certify RUN`: an empirical stability certificate of a trained policy under its fitted
//! V. It runs the closed loop from sampled start states in the simulator and reports how often
//! V decreases along the rollouts, and the largest sub-level set of V inside which it always
//! did: an empirical region of attraction, `{s : V(s) ≤ ℓ*}`.
//!
//! A transition `s → s'` *holds* when `V(s') < V(s)`, or when `s` is already within the goal
//! neighbourhood `V(s) ≤ v_goal` (where V is flat and a step may wobble): `v_goal` is
//! `goal_fraction` (1%) of the median V of the start states. `ℓ*` is the least `V(s)` of a
//! transition that does not hold (∞ when all hold, then capped at the largest V seen): every
//! transition that starts inside `{V ≤ ℓ*}` — apart from that one, which sits on its edge —
//! decreased V. Episodes that terminate end their rollout at the terminal state.

use std::path::{Path, PathBuf};

use std::io::Write;

use anyhow::{bail, ensure, Context, Result};
use clap::Args;
use llpm_nn::TensorFile;
use llpm_proxy::RewardModel;
use llpm_sim::{AnyEnv, Env};
use serde::Serialize;

use llpm_core::config::RunConfig;
use llpm_core::episodes::{run_episodes, EpisodePolicy};
use llpm_core::eval::load_policy;
use llpm_core::files::write_atomic;

/// Most start states one certificate samples.
pub const MAX_EPISODES: usize = 100_000;

/// Check a trained policy's closed loop against its fitted V.
#[derive(Debug, Clone, Args)]
pub struct CertifyArgs {
    /// The run directory (`config.toml`, `policy.safetensors`, `proxy.safetensors`).
    pub run: PathBuf,
    /// Start states to sample (episodes from the env's reset distribution).
    #[arg(long, default_value_t = 100)]
    pub episodes: usize,
    /// Seed of the start states (its own stream: evaluation seeds differ from training's).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// The goal neighbourhood, as a fraction of the start states' median V.
    #[arg(long, default_value_t = 0.01)]
    pub goal_fraction: f64,
    /// Output directory (default `RUN/certify`).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The certificate, as `certify.json` holds it.
#[derive(Debug, Clone, Serialize)]
pub struct Certificate {
    /// The env.
    pub env: String,
    /// The run's method.
    pub method: String,
    /// Start states sampled.
    pub episodes: usize,
    /// Seed of the start states.
    pub seed: u64,
    /// Transitions checked.
    pub transitions: usize,
    /// Share of transitions with `V(s') < V(s)`.
    pub decrease_fraction: f64,
    /// Share of transitions that hold (decrease, or start in the goal neighbourhood).
    pub hold_fraction: f64,
    /// The goal neighbourhood `V ≤ v_goal`.
    pub v_goal: f64,
    /// `ℓ*`: the empirical region of attraction is `{V ≤ ℓ*}`.
    pub roa_level: f64,
    /// Whether every transition held (then `roa_level` is the largest V seen).
    pub all_held: bool,
    /// Share of start states inside `{V ≤ ℓ*}`.
    pub starts_inside: f64,
    /// Share of episodes whose last state is in the goal neighbourhood.
    pub reached_goal: f64,
    /// Median V of the start states.
    pub v_start_median: f64,
    /// `[step][episode]` V along the first rollouts (for the plot), at most 20.
    #[serde(skip)]
    pub traces: Vec<Vec<f64>>,
}

/// The figures of `V` along rollouts: `values[e]` is episode `e`'s V from its start state on.
pub fn certificate_of(values: &[Vec<f64>], goal_fraction: f64) -> Result<Certificate> {
    ensure!(!values.is_empty(), "no rollouts to certify");
    ensure!(
        goal_fraction.is_finite() && (0.0..1.0).contains(&goal_fraction),
        "--goal-fraction {goal_fraction}: expected a value in [0, 1)"
    );
    let mut starts: Vec<f64> = values.iter().map(|v| v[0]).collect();
    ensure!(
        starts.iter().all(|v| v.is_finite()),
        "V is not finite at a start state"
    );
    starts.sort_by(f64::total_cmp);
    let v_start_median = starts[starts.len() / 2];
    let v_goal = goal_fraction * v_start_median;
    let (mut transitions, mut decreases, mut holds) = (0usize, 0usize, 0usize);
    let mut roa_level = f64::INFINITY;
    let mut v_max = f64::NEG_INFINITY;
    for v in values {
        for pair in v.windows(2) {
            let (now, next) = (pair[0], pair[1]);
            ensure!(
                now.is_finite() && next.is_finite(),
                "V is not finite along a rollout"
            );
            transitions += 1;
            v_max = v_max.max(now).max(next);
            let decreased = next < now;
            decreases += usize::from(decreased);
            if decreased || now <= v_goal {
                holds += 1;
            } else {
                roa_level = roa_level.min(now);
            }
        }
    }
    ensure!(
        transitions > 0,
        "no transitions: every rollout ended at its start"
    );
    let all_held = roa_level.is_infinite();
    if all_held {
        roa_level = v_max;
    }
    let inside = starts.iter().filter(|&&v| v <= roa_level).count();
    let reached = values
        .iter()
        .filter(|v| v.last().is_some_and(|&last| last <= v_goal))
        .count();
    let n = values.len() as f64;
    Ok(Certificate {
        env: String::new(),
        method: String::new(),
        episodes: values.len(),
        seed: 0,
        transitions,
        decrease_fraction: decreases as f64 / transitions as f64,
        hold_fraction: holds as f64 / transitions as f64,
        v_goal,
        roa_level,
        all_held,
        starts_inside: inside as f64 / n,
        reached_goal: reached as f64 / n,
        v_start_median,
        traces: values.iter().take(20).cloned().collect(),
    })
}

/// What `llpm certify` wrote.
#[derive(Debug, Clone)]
pub struct CertifyOutcome {
    /// The certificate.
    pub certificate: Certificate,
    /// `certify.json` and `certify.png`.
    pub files: (PathBuf, PathBuf),
}

impl std::fmt::Display for CertifyOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let c = &self.certificate;
        writeln!(
            f,
            "{} {}: V decreased on {:.1}% of {} closed-loop transitions from {} start states (seed {}); {:.1}% held (decrease, or V ≤ {:.4} at the goal)",
            c.env,
            c.method,
            100.0 * c.decrease_fraction,
            c.transitions,
            c.episodes,
            c.seed,
            100.0 * c.hold_fraction,
            c.v_goal
        )?;
        let edge = if c.all_held {
            "every transition held: the level is the largest V seen"
        } else {
            "the least V of a transition that did not decrease"
        };
        writeln!(
            f,
            "empirical region of attraction {{V ≤ {:.4}}} ({edge}); {:.1}% of the start states inside (median start V {:.4}); {:.1}% of the rollouts ended in the goal neighbourhood",
            c.roa_level,
            100.0 * c.starts_inside,
            c.v_start_median,
            100.0 * c.reached_goal
        )?;
        write!(f, "-> {:?}, {:?}", self.files.0, self.files.1)
    }
}

/// Runs `llpm certify`.
///
/// # Errors
/// A run directory without a readable config, policy or proxy; a run whose reward has no V
/// (GAIfO, the task reward); a rollout that fails; outputs that cannot be written.
pub fn run(args: &CertifyArgs) -> Result<CertifyOutcome> {
    ensure!(
        (1..=MAX_EPISODES).contains(&args.episodes),
        "--episodes {}: expected 1 to {MAX_EPISODES}",
        args.episodes
    );
    let config_path = args.run.join("config.toml");
    let text = std::fs::read_to_string(&config_path).with_context(|| {
        format!(
            "reading {config_path:?} (is {:?} a run directory?)",
            args.run
        )
    })?;
    let config: RunConfig =
        toml::from_str(&text).with_context(|| format!("{config_path:?}: not a run config"))?;
    let env = AnyEnv::from_config(&config.env)
        .with_context(|| format!("{config_path:?}: building the env"))?;
    let policy = load_policy(&args.run.join("policy.safetensors"), env.spec())?;
    let proxy_path = args.run.join("proxy.safetensors");
    let file = TensorFile::open(&proxy_path).with_context(|| format!("reading {proxy_path:?}"))?;
    let reward =
        RewardModel::read_from(&file).with_context(|| format!("reading {proxy_path:?}"))?;
    let RewardModel::Proxy(proxy) = reward else {
        bail!(
            "{proxy_path:?}: the run's reward model ({}) has no V to certify with; certify a run of llpm, llpm-paper, quadratic or lyap-risk",
            config.train.method
        );
    };
    let d = env.spec().obs_dim();
    ensure!(
        proxy.model.obs_dim() == d,
        "{proxy_path:?}: V takes {} observations, the env has {d}",
        proxy.model.obs_dim()
    );
    let episodes = run_episodes(
        &env,
        EpisodePolicy::Trained(&policy),
        args.seed,
        args.episodes,
        true,
        || (),
    )?;
    let longest = episodes.iter().map(|e| e.length + 1).max().unwrap_or(1);
    let mut scratch = proxy.model.scratch(longest);
    let values: Vec<Vec<f64>> = episodes
        .iter()
        .map(|e| {
            let mut v = vec![0.0f32; e.length + 1];
            proxy
                .model
                .values_into(&e.observations, &mut scratch, &mut v);
            v.into_iter().map(f64::from).collect()
        })
        .collect();
    let mut certificate = certificate_of(&values, args.goal_fraction)?;
    certificate.env = env.spec().name.clone();
    certificate.method = config.train.method.to_string();
    certificate.episodes = args.episodes;
    certificate.seed = args.seed;
    let out = args.out.clone().unwrap_or_else(|| args.run.join("certify"));
    std::fs::create_dir_all(&out).with_context(|| format!("creating {out:?}"))?;
    let json = out.join("certify.json");
    let text = serde_json::to_string_pretty(&certificate)?;
    write_atomic(&json, |w| w.write_all(text.as_bytes()))?;
    let png = out.join("certify.png");
    crate::report::certify_plot(&certificate, &png)?;
    Ok(CertifyOutcome {
        certificate,
        files: (json, png),
    })
}

/// Reads `RUN/certify/certify.json` if `llpm certify` wrote one (for `llpm report`).
pub fn read_certificate(run: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(run.join("certify").join("certify.json")).ok()?;
    serde_json::from_str(&text).ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_region_of_attraction_ends_at_the_first_ascent() {
        // Two rollouts: one decreases all the way; the other rises once at V = 3.
        let values = vec![
            vec![10.0, 5.0, 2.0, 1.0, 0.01, 0.012],
            vec![4.0, 3.0, 3.5, 1.0, 0.5],
        ];
        let c = certificate_of(&values, 0.01).unwrap();
        assert_eq!(c.transitions, 9);
        // The wobble at 0.01 is inside the goal neighbourhood (1% of the median start V 10).
        assert!((c.v_goal - 0.1).abs() < 1e-12);
        assert_eq!(c.roa_level, 3.0);
        assert!(!c.all_held);
        assert!((c.decrease_fraction - 7.0 / 9.0).abs() < 1e-12);
        assert!((c.hold_fraction - 8.0 / 9.0).abs() < 1e-12);
        // Neither start (10 and 4) lies inside {V ≤ 3}; the first rollout ended at the goal.
        assert_eq!(c.starts_inside, 0.0);
        assert_eq!(c.reached_goal, 0.5);
    }

    #[test]
    fn when_every_step_decreases_the_region_is_everything_seen() {
        let values = vec![vec![2.0, 1.0, 0.5], vec![8.0, 4.0, 0.0]];
        let c = certificate_of(&values, 0.01).unwrap();
        assert!(c.all_held);
        assert_eq!(c.roa_level, 8.0);
        assert_eq!(c.starts_inside, 1.0);
        assert_eq!(c.decrease_fraction, 1.0);
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert!(certificate_of(&[], 0.01).is_err());
        assert!(certificate_of(&[vec![1.0]], 0.01).is_err());
        assert!(certificate_of(&[vec![1.0, f64::NAN]], 0.01).is_err());
        assert!(certificate_of(&[vec![1.0, 0.5]], 1.5).is_err());
    }
}
