//! Running whole episodes of one env with a policy, in parallel and reproducibly: what
//! `llpm expert` and `llpm eval` share.
//!
//! Seeding: episode `k` of a run with seed `S` resets its env with
//! `derive_seed(S, ENV_STREAM, k)` (as env `k` of `VecEnv::from_config(.., S)` starts), and the
//! random policy of that episode draws from `ChaCha8Rng` seeded with
//! `derive_seed(S, RANDOM_POLICY_STREAM, k)`. Episodes run on rayon but each owns its RNGs,
//! so results do not depend on the thread count.
#![cfg(feature = "train")]

use anyhow::{Context, Result};
use clap::ValueEnum;
use llpm_nn::{Policy, PolicyScratch};
use llpm_sim::car::{DrivingFigures, DrivingSummary};
use llpm_sim::{
    derive_seed, ActionSpace, AnyEnv, AnyExpert, Env, EnvSpec, Expert, TerminationMeaning,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::Serialize;

pub use llpm_sim::streams::{ENV_STREAM, RANDOM_POLICY_STREAM};

/// The env seed of episode `k` of a run seeded with `seed`.
pub fn episode_seed(seed: u64, k: usize) -> u64 {
    derive_seed(seed, ENV_STREAM, k as u64)
}

/// A built-in policy, as `--policy` names it (a trained policy is a [`EpisodePolicy::Trained`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// Uniform random actions: a uniform index for a discrete space, uniform in the bounds
    /// (`[-1, 1]`) per entry for a continuous one.
    Random,
    /// The env's built-in expert controller (`AnyExpert::for_env`).
    Expert,
}

/// The policy episodes run with.
#[derive(Debug, Clone, Copy)]
pub enum EpisodePolicy<'a> {
    /// A built-in policy.
    Builtin(PolicyKind),
    /// A trained policy, acting deterministically (its mean or arg-max action).
    Trained(&'a Policy),
}

impl From<PolicyKind> for EpisodePolicy<'_> {
    fn from(kind: PolicyKind) -> Self {
        EpisodePolicy::Builtin(kind)
    }
}

/// One finished episode.
#[derive(Debug, Clone)]
pub struct Episode {
    /// Sum of task rewards (in f64).
    pub task_return: f64,
    /// Steps taken.
    pub length: usize,
    /// Ended by termination (`true`) or truncation.
    pub terminated: bool,
    /// When recorded: every observation, the reset one first, row-major `[length + 1][obs_dim]`.
    pub observations: Vec<f32>,
    /// How the car was driven (car envs only): every step's noise-free features and command.
    pub driving: Option<DrivingFigures>,
    /// For a trained policy with continuous actions: the steps whose deterministic (mean)
    /// action lay outside the action box in some entry, before the env clipped it.
    pub beyond_box_steps: Option<usize>,
}

impl Episode {
    /// Whether the episode succeeded: it reached the goal where termination means success,
    /// it never failed where termination means failure.
    pub fn succeeded(&self, meaning: TerminationMeaning) -> bool {
        match meaning {
            TerminationMeaning::Success => self.terminated,
            TerminationMeaning::Failure => !self.terminated,
        }
    }
}

/// Runs `episodes` episodes of `env` (a freshly built prototype, cloned per episode) with
/// `policy`, seeded from `seed` as the module docs say. With `record`, each episode keeps its
/// observations. Calls `on_done` once per finished episode (for a progress bar).
pub fn run_episodes(
    env: &AnyEnv,
    policy: EpisodePolicy<'_>,
    seed: u64,
    episodes: usize,
    record: bool,
    on_done: impl Fn() + Sync,
) -> Result<Vec<Episode>> {
    run_episode_range(env, policy, seed, 0..episodes, record, on_done)
}

/// As [`run_episodes`] for the episodes numbered `range` (episode `k` seeded as above).
pub fn run_episode_range(
    env: &AnyEnv,
    policy: EpisodePolicy<'_>,
    seed: u64,
    range: std::ops::Range<usize>,
    record: bool,
    on_done: impl Fn() + Sync,
) -> Result<Vec<Episode>> {
    let expert = match policy {
        EpisodePolicy::Builtin(PolicyKind::Expert) => Some(AnyExpert::for_env(env)),
        _ => None,
    };
    range
        .into_par_iter()
        .map(|k| {
            let mut env = env.clone();
            let mut actor = Actor::of(policy, expert.as_ref(), seed, k);
            let episode = run_episode(
                &mut env,
                &mut actor,
                episode_seed(seed, k),
                record,
                &mut |_, _| {},
            )
            .with_context(|| format!("episode {k}"));
            on_done();
            episode
        })
        .collect()
}

/// Episode `k` of [`run_episodes`]`(env, policy, seed, ..)` again, alone (the same starts,
/// actions and result), calling `watch(env, t)` with the env after its reset (`t = 0`) and
/// after each step `t = 1..=length`: what `llpm eval --video` draws.
///
/// # Errors
/// As [`run_episodes`].
pub fn watch_episode(
    env: &AnyEnv,
    policy: EpisodePolicy<'_>,
    seed: u64,
    k: usize,
    mut watch: impl FnMut(&AnyEnv, usize),
) -> Result<Episode> {
    let expert = match policy {
        EpisodePolicy::Builtin(PolicyKind::Expert) => Some(AnyExpert::for_env(env)),
        _ => None,
    };
    let mut env = env.clone();
    let mut actor = Actor::of(policy, expert.as_ref(), seed, k);
    run_episode(
        &mut env,
        &mut actor,
        episode_seed(seed, k),
        false,
        &mut watch,
    )
    .with_context(|| format!("episode {k}"))
}

/// The policy of one episode, with its own state.
enum Actor<'a> {
    Random(ChaCha8Rng),
    Expert(AnyExpert),
    /// The policy, its buffers and a log-probability slot.
    Trained(&'a Policy, PolicyScratch, [f32; 1]),
}

impl<'a> Actor<'a> {
    /// The actor of episode `k` of a run with seed `seed` (`expert`: the env's, for
    /// [`PolicyKind::Expert`]).
    fn of(policy: EpisodePolicy<'a>, expert: Option<&AnyExpert>, seed: u64, k: usize) -> Self {
        match (policy, expert) {
            (EpisodePolicy::Trained(p), _) => Actor::Trained(p, p.scratch(1), [0.0]),
            (_, Some(x)) => Actor::Expert(x.clone()),
            (_, None) => Actor::Random(ChaCha8Rng::seed_from_u64(derive_seed(
                seed,
                RANDOM_POLICY_STREAM,
                k as u64,
            ))),
        }
    }

    fn act(&mut self, env: &AnyEnv, obs: &[f32], action: &mut [f32]) {
        match self {
            Actor::Expert(x) => x.act(env, obs, action),
            Actor::Random(rng) => random_action(&env.spec().action_space, rng, action),
            Actor::Trained(policy, scratch, logp) => {
                let mode: Option<&mut ChaCha8Rng> = None;
                // The env clips a continuous action to its box.
                policy.act_into(obs, scratch, mode, action, logp);
            }
        }
    }
}

/// Writes a uniform random action of `space` into `action`.
pub fn random_action(space: &ActionSpace, rng: &mut ChaCha8Rng, action: &mut [f32]) {
    match space {
        ActionSpace::Discrete { n } => action[0] = rng.random_range(0..*n) as f32,
        ActionSpace::Continuous { low, high } => {
            for ((a, &lo), &hi) in action.iter_mut().zip(low).zip(high) {
                *a = rng.random_range(lo..=hi);
            }
        }
    }
}

fn run_episode(
    env: &mut AnyEnv,
    actor: &mut Actor<'_>,
    seed: u64,
    record: bool,
    watch: &mut dyn FnMut(&AnyEnv, usize),
) -> Result<Episode> {
    let spec = env.spec();
    let mut obs = vec![0.0f32; spec.obs_dim()];
    let mut action = vec![0.0f32; spec.action_dim()];
    let mut observations = Vec::new();
    env.reset(Some(seed), &mut obs);
    if let Actor::Expert(x) = actor {
        x.reset();
    }
    if record {
        observations.extend_from_slice(&obs);
    }
    watch(env, 0);
    let (mut task_return, mut length) = (0.0f64, 0usize);
    let mut quality = match &*env {
        AnyEnv::Car(car) => Some(car.driving_quality()),
        _ => None,
    };
    let bounds = match (&*actor, &env.spec().action_space) {
        (Actor::Trained(..), ActionSpace::Continuous { low, high }) => {
            Some((low.clone(), high.clone()))
        }
        _ => None,
    };
    let mut beyond = 0usize;
    loop {
        actor.act(env, &obs, &mut action);
        if let Some((low, high)) = &bounds {
            let outside = action
                .iter()
                .zip(low.iter().zip(high))
                .any(|(a, (lo, hi))| a < lo || a > hi);
            beyond += usize::from(outside);
        }
        if let (Some(q), AnyEnv::Car(car)) = (quality.as_mut(), &*env) {
            q.push(&car.features(), &car.command_of(&action));
        }
        let info = env
            .step(&action, &mut obs)
            .with_context(|| format!("step {length}: action {action:?}"))?;
        task_return += f64::from(info.task_reward);
        length += 1;
        if record {
            observations.extend_from_slice(&obs);
        }
        watch(env, length);
        if info.terminated || info.truncated {
            let reached_end = match &*env {
                AnyEnv::Car(car) => car.at_path_end(),
                _ => false,
            };
            return Ok(Episode {
                task_return,
                length,
                terminated: info.terminated,
                observations,
                driving: quality.map(|q| q.figures(reached_end)),
                beyond_box_steps: bounds.as_ref().map(|_| beyond),
            });
        }
    }
}

/// Mean, population standard deviation, min and max of some values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Moments {
    /// Mean.
    pub mean: f64,
    /// Standard deviation (population: divided by `n`).
    pub std: f64,
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Moments {
    /// The moments of `values`, summed in order; all zero for no values.
    pub fn of(values: impl Iterator<Item = f64> + Clone) -> Self {
        let n = values.clone().count();
        if n == 0 {
            return Self {
                mean: 0.0,
                std: 0.0,
                min: 0.0,
                max: 0.0,
            };
        }
        let mean = values.clone().sum::<f64>() / n as f64;
        let var = values.clone().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        let (min, max) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
        Self {
            mean,
            std: var.sqrt(),
            min,
            max,
        }
    }
}

/// What a set of episodes scored: the part of `expert`'s summary and `eval`'s report they share.
#[derive(Debug, Clone, Serialize)]
pub struct EpisodeSummary {
    /// Number of episodes.
    pub episodes: usize,
    /// Task return per episode.
    pub task_return: Moments,
    /// Steps per episode.
    pub length: Moments,
    /// Episodes that ended by termination.
    pub terminated: usize,
    /// Episodes that ended by truncation (time limit, end of path).
    pub truncated: usize,
    /// What termination means for this env: `success` or `failure`.
    pub termination_meaning: &'static str,
    /// Successful episodes: terminated ones where termination means success, the others
    /// (never failed) where it means failure.
    pub successes: usize,
    /// How the car was driven (car envs only), the time to the end against the expert's on
    /// the same starts where the caller measured it ([`EpisodeSummary::with_reference`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub driving: Option<DrivingSummary>,
    /// For a trained policy with continuous actions: the share of steps whose deterministic
    /// (mean) action lay outside the action box, so that the env's clip decided it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub action_beyond_box: Option<f64>,
}

impl EpisodeSummary {
    /// Summarises `episodes` of an env with `spec`.
    pub fn of(spec: &EnvSpec, episodes: &[Episode]) -> Self {
        let terminated = episodes.iter().filter(|e| e.terminated).count();
        let truncated = episodes.len() - terminated;
        let (termination_meaning, successes) = match spec.termination {
            TerminationMeaning::Success => ("success", terminated),
            TerminationMeaning::Failure => ("failure", truncated),
        };
        Self {
            episodes: episodes.len(),
            task_return: Moments::of(episodes.iter().map(|e| e.task_return)),
            length: Moments::of(episodes.iter().map(|e| e.length as f64)),
            terminated,
            truncated,
            termination_meaning,
            successes,
            driving: driving_summary(episodes, None),
            action_beyond_box: beyond_box_share(episodes),
        }
    }

    /// The same summary with the car's time to the end compared with `reference_time_to_end_s`
    /// (the expert's on the same starts, [`reference_time_to_end`]).
    pub fn with_reference(
        mut self,
        episodes: &[Episode],
        reference_time_to_end_s: Option<f64>,
    ) -> Self {
        self.driving = driving_summary(episodes, reference_time_to_end_s);
        self
    }
}

/// The share of the steps of `episodes` whose mean action lay outside the action box, for
/// episodes of a trained continuous policy.
fn beyond_box_share(episodes: &[Episode]) -> Option<f64> {
    let counted: Vec<(usize, usize)> = episodes
        .iter()
        .filter_map(|e| e.beyond_box_steps.map(|b| (b, e.length)))
        .collect();
    let steps: usize = counted.iter().map(|c| c.1).sum();
    (steps > 0).then(|| counted.iter().map(|c| c.0).sum::<usize>() as f64 / steps as f64)
}

/// The [`DrivingSummary`] of car episodes (`None` for other envs).
pub fn driving_summary(
    episodes: &[Episode],
    reference_time_to_end_s: Option<f64>,
) -> Option<DrivingSummary> {
    let figures: Vec<DrivingFigures> = episodes.iter().filter_map(|e| e.driving).collect();
    (!figures.is_empty()).then(|| DrivingSummary::of(&figures, reference_time_to_end_s))
}

/// The expert's mean time to the end of the path (s) over `episodes` episodes seeded from
/// `seed` as [`run_episodes`] seeds them (the starts a policy evaluated with the same seed
/// had); `None` for an env other than the car, or if the expert never reached the end.
///
/// # Errors
/// A failed episode.
pub fn reference_time_to_end(env: &AnyEnv, seed: u64, episodes: usize) -> Result<Option<f64>> {
    if !matches!(env, AnyEnv::Car(_)) {
        return Ok(None);
    }
    let expert = run_episodes(env, PolicyKind::Expert.into(), seed, episodes, false, || {})?;
    Ok(driving_summary(&expert, None).and_then(|d| d.time_to_end_s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_sim::EnvConfig;

    #[test]
    fn moments_of_known_values() {
        let m = Moments::of([1.0, 2.0, 3.0, 4.0].into_iter());
        assert_eq!((m.mean, m.min, m.max), (2.5, 1.0, 4.0));
        assert!((m.std - 1.25f64.sqrt()).abs() < 1e-12);
        assert_eq!(Moments::of(std::iter::empty()).mean, 0.0);
    }

    #[test]
    fn episodes_are_reproducible_and_expert_beats_random_on_acrobot() {
        let env = AnyEnv::from_config(&EnvConfig::named("acrobot").unwrap()).unwrap();
        let a = run_episodes(&env, PolicyKind::Random.into(), 3, 4, true, || {}).unwrap();
        let b = run_episodes(&env, PolicyKind::Random.into(), 3, 4, true, || {}).unwrap();
        assert_eq!(a[2].observations, b[2].observations);
        assert_eq!(a[0].observations.len(), (a[0].length + 1) * 6);
        let x = run_episodes(&env, PolicyKind::Expert.into(), 3, 4, false, || {}).unwrap();
        let spec = env.spec();
        let (ra, rx) = (EpisodeSummary::of(spec, &a), EpisodeSummary::of(spec, &x));
        assert!(rx.task_return.mean > ra.task_return.mean);
        assert_eq!(rx.successes, 4);
    }

    #[test]
    fn random_actions_stay_in_the_space() {
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let space = ActionSpace::Discrete { n: 3 };
        let mut a = [0.0f32];
        for _ in 0..100 {
            random_action(&space, &mut rng, &mut a);
            assert!(space.check(&a).is_ok());
        }
        let space = ActionSpace::Continuous {
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        };
        let mut a = [0.0f32; 2];
        for _ in 0..100 {
            random_action(&space, &mut rng, &mut a);
            assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
        }
    }
}
