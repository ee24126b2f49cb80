//! `llpm bench scale`: env steps per second of whole training runs (actor processes over
//! iceoryx2, proxy reward in the actors, PPO in the learner) with 1 and 2 actor processes,
//! synchronous and with `max_lag = 1`, and the learner's CPU while it waits for rollouts;
//! then each run's phases (publish, collect, validate, reward, advantages, update, record)
//! as shares of its training loop, so that the serial part of an iteration is visible.
//!
//! Each run is a real `llpm train` pipeline in a temporary directory; the figure is
//! `env steps / training-loop seconds` (the proxy fit and the evaluation are not timed).
//! "vs 1 actor" compares within one max_lag; "vs first" with the env's first row (1 actor,
//! synchronous by default).

use anyhow::{Context, Result};
use clap::Args;

use crate::config::load_run_config;
use crate::train::{train, ExpertSource, PhaseTimes, Start};

/// Measure training throughput against the number of actor processes.
#[derive(Debug, Args)]
pub struct ScaleBenchArgs {
    /// Envs to measure (repeatable) [default: car, hopper-standing, walker-standing].
    #[arg(long = "env", value_name = "ENV")]
    envs: Vec<String>,
    /// PPO iterations per run.
    #[arg(long, default_value_t = 30)]
    iterations: usize,
    /// Actor process counts to compare (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "1,2")]
    actors: Vec<usize>,
    /// max_lag settings to compare (comma-separated; 0 is synchronous PPO).
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    max_lag: Vec<u64>,
    /// Run seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Override a config key of every run, e.g. `--set ppo.epochs=4`; repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    sets: Vec<String>,
}

/// Runs `llpm bench scale`.
pub fn run(args: ScaleBenchArgs) -> Result<()> {
    anyhow::ensure!(args.iterations > 0, "--iterations must be at least 1");
    anyhow::ensure!(
        args.actors.iter().all(|&a| a > 0),
        "--actors counts must be at least 1"
    );
    let envs = if args.envs.is_empty() {
        ["car", "hopper-standing", "walker-standing"]
            .map(String::from)
            .to_vec()
    } else {
        args.envs.clone()
    };
    let dir = tempfile::tempdir().context("creating a temporary directory")?;
    println!(
        "scale bench: whole training runs of {} iterations (LLPM proxy reward in the actors), {} cores",
        args.iterations,
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    println!(
        "{:<16} {:>7} {:>7} {:>14} {:>11} {:>11} {:>9} {:>16}",
        "env",
        "actors",
        "max_lag",
        "env steps/s",
        "vs 1 actor",
        "vs first",
        "stale",
        "learner wait CPU"
    );
    let mut phases: Vec<(String, usize, u64, PhaseTimes)> = Vec::new();
    for env in &envs {
        let mut first = None;
        for &lag in &args.max_lag {
            let mut base = None;
            for &actors in &args.actors {
                let probe = load_run_config(Some(env), None, &args.sets)?;
                let per_iter = actors * probe.actors.envs_per_actor * probe.actors.steps_per_env;
                let sets = vec![
                    format!("actors.actors={actors}"),
                    format!("actors.max_lag={lag}"),
                    format!("train.total_steps={}", per_iter * args.iterations),
                    "train.eval_episodes=1".into(),
                    "train.checkpoint_every=0".into(),
                    "proxy.updates=200".into(),
                    format!("seed={}", args.seed),
                ];
                let sets: Vec<String> = sets.into_iter().chain(args.sets.iter().cloned()).collect();
                let config = load_run_config(Some(env), None, &sets)?;
                let run_dir = dir.path().join(format!("{env}-{actors}-{lag}"));
                let summary = train(&config, &Start::New(ExpertSource::BuiltIn), &run_dir)
                    .with_context(|| format!("bench run {env}, {actors} actors, max_lag {lag}"))?;
                let rate = summary.env_steps as f64 / summary.train_seconds;
                let ratio = rate / *base.get_or_insert(rate);
                let vs_first = rate / *first.get_or_insert(rate);
                let t = summary.transport;
                println!(
                    "{:<16} {:>7} {:>7} {:>14.0} {:>10.2}x {:>10.2}x {:>9} {:>15.1}%",
                    env,
                    actors,
                    lag,
                    rate,
                    ratio,
                    vs_first,
                    t.stale,
                    100.0 * t.wait_cpu_s / t.wait_s.max(1e-9)
                );
                phases.push((env.clone(), actors, lag, summary.phases));
            }
        }
    }
    print_phases(&phases, args.iterations);
    Ok(())
}

/// The table of each run's phases as shares of its training loop, the loop's milliseconds
/// per iteration, and for a synchronous run of N > 1 actors the most N actors can gain over
/// one (see [`sync_bound`]).
fn print_phases(rows: &[(String, usize, u64, PhaseTimes)], iterations: usize) {
    println!();
    println!(
        "phases of the training loop, % of its wall time (collect: the learner waits for the actors' batches; the rest runs on the learner while synchronous actors wait)"
    );
    print!("{:<16} {:>7} {:>7}", "env", "actors", "max_lag");
    for (name, _) in PhaseTimes::default().named() {
        print!(" {name:>10}");
    }
    println!(" {:>10} {:>9} {:>10}", "other", "ms/iter", "sync bound");
    for (env, actors, lag, p) in rows {
        let total = p.total_s.max(1e-9);
        print!("{env:<16} {actors:>7} {lag:>7}");
        let mut timed = 0.0;
        for (_, s) in p.named() {
            timed += s;
            print!(" {:>9.1}%", 100.0 * s / total);
        }
        let one = rows
            .iter()
            .find(|(e, a, l, _)| e == env && *a == 1 && *l == 0)
            .map(|r| &r.3);
        let bound = match one {
            Some(one) if *lag == 0 && *actors > 1 => format!("{:.2}x", sync_bound(one, *actors)),
            _ => "-".into(),
        };
        println!(
            " {:>9.1}% {:>9.2} {:>10}",
            100.0 * (total - timed).max(0.0) / total,
            1e3 * p.total_s / iterations as f64,
            bound
        );
    }
    println!(
        "sync bound: N actors over 1, synchronous, if the N actors collect in the time one does (a core each) and the learner's phases that grow with the samples (validate, reward, advantages, update) take N times as long: N / (1 + (N - 1) x their share of the 1-actor loop)"
    );
}

/// The most `actors` synchronous actors can gain over the 1-actor run `one`: their batches
/// are collected in parallel in the time of one, publish and record stay as they are, and the
/// phases proportional to the samples grow `actors`-fold.
fn sync_bound(one: &PhaseTimes, actors: usize) -> f64 {
    let per_sample = one.validate_s + one.reward_s + one.advantages_s + one.update_s;
    let share = per_sample / one.total_s.max(1e-9);
    let n = actors as f64;
    n / (1.0 + (n - 1.0) * share)
}
