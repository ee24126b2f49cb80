//! `llpm bench ppo`: PPO update throughput (samples × epochs per second) for every env's
//! observation and action sizes, on one rayon thread and on the default pool, and the
//! whole-iteration rate (actors collecting + the update) in env steps per second.
//!
//! The update is measured on batches collected once by an [`Actor`] on the env itself (task
//! reward), then updated on repeatedly; the figure is the median over `--updates` timed
//! updates after one warm-up. Compare with `tools/sb3_ppo_bench.py` (stable-baselines3).

use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use llpm_actors::Actor;
use llpm_learner::{Ppo, PpoConfig};
use llpm_nn::PolicyAction;
use llpm_proxy::RewardModel;
use llpm_sim::{derive_seed, ActionSpace, EnvConfig, EnvName, EnvSpec};
use llpm_transport::{RolloutBatch, RolloutExpect, RolloutHeader, RolloutLayout};

use crate::config::load_run_config;

/// Measure PPO update samples/s (samples × epochs / update seconds) for a 64×64 policy and
/// value net at minibatch 64, and whole-iteration env steps/s (actors + update), per env.
///
/// The update runs on `--samples` samples collected once by an actor on each env, with
/// 1 rayon thread and with the default pool. The whole iteration uses the env's run config
/// (configs/ENV.toml or the defaults) for `[env]` and `[actors]`, the task reward, and the
/// same PPO shape.
#[derive(Debug, Args)]
pub struct PpoBenchArgs {
    /// Envs to measure (repeatable) [default: all].
    #[arg(long = "env", value_name = "ENV", value_parser = env_names())]
    envs: Vec<String>,
    /// Timed updates per measurement (the median is reported), after one warm-up update.
    #[arg(long, default_value_t = 3)]
    updates: usize,
    /// Timed whole iterations per env, after one warm-up iteration.
    #[arg(long, default_value_t = 3)]
    iterations: usize,
    /// Samples per update (an actor collects `8 × samples/8` env steps).
    #[arg(long, default_value_t = 2048)]
    samples: usize,
    /// Epochs per update.
    #[arg(long, default_value_t = 10)]
    epochs: usize,
    /// Minibatch size.
    #[arg(long, default_value_t = 64)]
    minibatch: usize,
    /// Samples per parallel gradient chunk [default: the `[ppo]` default]; smaller than the
    /// minibatch, chunks run on rayon threads.
    #[arg(long)]
    chunk: Option<usize>,
    /// Seed of the envs, the actors and the network init.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// Envs the update measurement collects on in parallel (`samples / ENVS` steps each).
const ENVS: usize = 8;

fn env_names() -> clap::builder::PossibleValuesParser {
    EnvName::ALL.map(EnvName::as_str).into()
}

/// Runs `llpm bench ppo`, printing a table per measurement.
///
/// # Errors
/// Bad arguments or an env that cannot be built.
pub fn run(args: PpoBenchArgs) -> Result<()> {
    anyhow::ensure!(
        args.updates > 0 && args.iterations > 0 && args.samples >= ENVS && args.epochs > 0,
        "--updates, --iterations and --epochs must be at least 1, --samples at least {ENVS}"
    );
    anyhow::ensure!(
        args.minibatch > 0 && args.minibatch <= args.samples,
        "--minibatch must be in 1..=--samples"
    );
    let envs: Vec<String> = if args.envs.is_empty() {
        EnvName::ALL
            .iter()
            .map(|n| n.as_str().to_string())
            .collect()
    } else {
        args.envs.clone()
    };
    let defaults = PpoConfig::default();
    let ppo_config = PpoConfig {
        hidden: vec![64, 64],
        epochs: args.epochs,
        minibatch_size: args.minibatch,
        chunk_size: args.chunk.unwrap_or(defaults.chunk_size),
        target_kl: 0.0,
        ..defaults
    };
    anyhow::ensure!(ppo_config.chunk_size > 0, "--chunk must be at least 1");
    let threads = rayon::current_num_threads();
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .context("starting a 1-thread rayon pool")?;

    let samples = args.samples / ENVS * ENVS;
    println!(
        "PPO update: 64x64 tanh policy and value nets, {samples} samples x {} epochs, minibatch {} (gradient chunks of {}), median of {} updates",
        args.epochs, args.minibatch, ppo_config.chunk_size, args.updates
    );
    println!(
        "{:<16} {:>4} {:>10} {:>18} {:>18}",
        "env",
        "obs",
        "act",
        "1 thread",
        format!("{threads} threads")
    );
    for name in &envs {
        let env = EnvConfig::named(name).with_context(|| format!("env `{name}`"))?;
        let mut update = UpdateBench::new(&env, samples / ENVS, &ppo_config, args.seed)?;
        let single = one.install(|| update.median_seconds(args.updates));
        let pooled = update.median_seconds(args.updates);
        let rate = |s: f64| (samples * args.epochs) as f64 / s;
        println!(
            "{:<16} {:>4} {:>10} {:>10.0} samples/s {:>10.0} samples/s",
            name,
            update.spec.obs_dim(),
            act_text(&update.spec),
            rate(single),
            rate(pooled)
        );
    }

    println!();
    println!(
        "Whole iteration: the env's run config [actors] (actor threads x envs x steps), task reward, same PPO shape, {} iterations after one warm-up",
        args.iterations
    );
    println!(
        "{:<16} {:>14} {:>10} {:>10} {:>14}",
        "env", "actors x E x T", "collect s", "update s", "env steps/s"
    );
    for name in &envs {
        let run = load_run_config(Some(name), None, &[])?;
        let a = &run.actors;
        let n = match a.actors {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        };
        let shape = (n, a.envs_per_actor, a.steps_per_env);
        let mut it = IterationBench::new(&run.env, shape, &ppo_config, args.seed)?;
        it.iteration()?;
        let (mut collect_s, mut update_s) = (0.0, 0.0);
        for _ in 0..args.iterations {
            let (c, u) = it.iteration()?;
            collect_s += c;
            update_s += u;
        }
        let steps = (n * a.envs_per_actor * a.steps_per_env * args.iterations) as f64;
        println!(
            "{:<16} {:>14} {:>10.3} {:>10.3} {:>14.0}",
            name,
            format!("{n}x{}x{}", a.envs_per_actor, a.steps_per_env),
            collect_s,
            update_s,
            steps / (collect_s + update_s)
        );
    }
    Ok(())
}

/// `3 (disc)` for a discrete action, else the action width.
fn act_text(spec: &EnvSpec) -> String {
    match &spec.action_space {
        ActionSpace::Discrete { n } => format!("{n} (disc)"),
        ActionSpace::Continuous { low, .. } => low.len().to_string(),
    }
}

fn policy_action(spec: &EnvSpec) -> PolicyAction {
    match &spec.action_space {
        ActionSpace::Discrete { n } => PolicyAction::Discrete { n: *n },
        ActionSpace::Continuous { low, .. } => PolicyAction::Continuous { act_dim: low.len() },
    }
}

/// What a learner expects of the batch that `header` heads (the bench made it itself).
fn expect(spec: &EnvSpec, header: &RolloutHeader) -> RolloutExpect {
    RolloutExpect {
        run_id: 1,
        obs_dim: spec.obs_dim(),
        act_dim: spec.action_dim(),
        steps: header.steps as usize,
        envs: header.envs as usize,
        discrete_actions: spec.action_space.discrete_n(),
        max_episode_steps: spec.max_episode_steps,
    }
}

/// One batch collected once, and a learner that updates on it again and again.
struct UpdateBench {
    spec: EnvSpec,
    ppo: Ppo,
    header: RolloutHeader,
    body: Vec<f32>,
}

impl UpdateBench {
    fn new(env: &EnvConfig, steps: usize, config: &PpoConfig, seed: u64) -> Result<Self> {
        let spec = llpm_sim::Env::spec(&llpm_sim::AnyEnv::from_config(env)?).clone();
        let ppo = Ppo::new(
            spec.obs_dim(),
            policy_action(&spec),
            config.clone(),
            derive_seed(seed, llpm_sim::streams::BENCH_STREAM, 0),
        );
        let mut actor = Actor::new(
            0,
            env,
            ENVS,
            steps,
            seed,
            ppo.policy.clone(),
            RewardModel::Task,
        )?;
        let mut body = vec![0.0; actor.layout().body_len()];
        let header = actor.collect(1, 0, &mut body)?;
        Ok(Self {
            spec,
            ppo,
            header,
            body,
        })
    }

    /// One warm-up update, then the median seconds of `n` updates.
    fn median_seconds(&mut self, n: usize) -> f64 {
        let batch = RolloutBatch::parse(self.header, &self.body, &expect(&self.spec, &self.header))
            .expect("the bench's own batch validates");
        let batches = [batch];
        let terminal = terminal_zeros(&batches);
        self.ppo.update(&batches, 0, &terminal, 0.0);
        let mut secs: Vec<f64> = (0..n)
            .map(|_| {
                let start = Instant::now();
                self.ppo.update(&batches, 0, &terminal, 0.0);
                start.elapsed().as_secs_f64()
            })
            .collect();
        secs.sort_by(f64::total_cmp);
        secs[n / 2]
    }
}

/// `llpm train`'s loop without metrics: actor threads collect, then one update.
struct IterationBench {
    spec: EnvSpec,
    ppo: Ppo,
    actors: Vec<Actor>,
    bodies: Vec<Vec<f32>>,
    version: u64,
}

impl IterationBench {
    /// `shape` is (actors, envs per actor, steps per env).
    fn new(
        env: &EnvConfig,
        (n, e, t): (usize, usize, usize),
        config: &PpoConfig,
        seed: u64,
    ) -> Result<IterationBench> {
        anyhow::ensure!(e > 0 && t > 0, "[actors] envs and steps must be at least 1");
        let spec = llpm_sim::Env::spec(&llpm_sim::AnyEnv::from_config(env)?).clone();
        let init = derive_seed(seed, llpm_sim::streams::BENCH_STREAM, 1);
        let ppo = Ppo::new(spec.obs_dim(), policy_action(&spec), config.clone(), init);
        let reward = || RewardModel::Task;
        let actors = (0..n)
            .map(|i| Actor::new(i as u32, env, e, t, seed, ppo.policy.clone(), reward()))
            .collect::<Result<Vec<_>, _>>()?;
        let layout: RolloutLayout = actors[0].layout();
        Ok(Self {
            spec,
            ppo,
            bodies: vec![vec![0.0; layout.body_len()]; n],
            actors,
            version: 0,
        })
    }

    /// One iteration; returns (collect seconds, update seconds).
    fn iteration(&mut self) -> Result<(f64, f64)> {
        let start = Instant::now();
        let version = self.version;
        let headers = std::thread::scope(|scope| {
            let handles: Vec<_> = self
                .actors
                .iter_mut()
                .zip(self.bodies.iter_mut())
                .map(|(actor, body)| scope.spawn(move || actor.collect(1, version, body)))
                .collect();
            handles
                .into_iter()
                .map(|h| h.join().expect("actor thread panicked"))
                .collect::<Result<Vec<_>, _>>()
        })?;
        let batches = headers
            .into_iter()
            .zip(&self.bodies)
            .map(|(h, body)| RolloutBatch::parse(h, body, &expect(&self.spec, &h)))
            .collect::<Result<Vec<_>, _>>()?;
        let collect_s = start.elapsed().as_secs_f64();
        let terminal = terminal_zeros(&batches);
        let start = Instant::now();
        self.ppo.update(&batches, 0, &terminal, 0.0);
        for actor in &mut self.actors {
            actor.set_weights(self.ppo.policy.clone(), RewardModel::Task)?;
        }
        self.version += 1;
        Ok((collect_s, start.elapsed().as_secs_f64()))
    }
}

/// A terminal value of 0 for every step of `batches` (the bench's env terminates rarely, and
/// what a terminal state is worth does not change an update's cost).
fn terminal_zeros(batches: &[RolloutBatch<'_>]) -> Vec<f32> {
    let steps = batches
        .iter()
        .map(|b| b.layout().steps * b.layout().envs)
        .sum();
    vec![0.0; steps]
}
