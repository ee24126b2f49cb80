//! Stage 3 of a training run: the iterations. Each publishes the learner's weights, gathers
//! one version's batches from the actors, runs the learner's step, and records the metrics;
//! a checkpoint follows every `train.checkpoint_every` iterations and SIGINT/SIGTERM.

use std::io::Write;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use llpm_learner::{IterationStats, Learner};
use llpm_sim::{AnyEnv, EnvSpec};
use llpm_transport::RolloutExpect;

use super::checkpoint::{self, CheckpointMeta};
use super::evaluate::normalized_score;
use super::metrics::{MetricsCsv, MetricsRow};
use super::phases::{Laps, PhaseTimes};
use super::progress_log::ProgressLog;
use super::push::{CarPusher, PushRecord};
use super::record::TrainRecorder;
use super::run_dir::RunDir;
use super::setup::{Plan, Setup};
use crate::config::{RunConfig, Scores};
use crate::files::write_atomic;
use crate::progress;
use crate::runtime::{keys, new_run_id, run_key, start_collector};
use crate::tensorboard::TensorBoard;
use llpm_learner::intake::{Collector, Counters, IntakeError, Interrupted};
use llpm_transport::record::fresh_path;

/// What stage 3 leaves for the last.
#[derive(Debug)]
pub struct Trained {
    /// The transport's final counts.
    pub counters: Counters,
    /// Wall seconds of the training loop, across resumes.
    pub train_seconds: f64,
    /// Env steps trained, over the whole run (across resumes).
    pub env_steps: usize,
    /// The policies pushed to a car (`--push-to`), with its answers.
    pub pushes: Vec<PushRecord>,
    /// Where the loop's wall time went (of this session's iterations when resuming).
    pub phases: PhaseTimes,
    /// The session's TensorBoard events (the figures go in at the end).
    pub tensorboard: TensorBoard,
}

/// The learner pauses this many milliseconds after each update (fault injection for tests: a
/// slow update, during which actors in lagged mode collect ahead).
pub const FAULT_SLOW_UPDATE_ENV: &str = "LLPM_FAULT_SLOW_UPDATE_MS";

/// Runs the plan's remaining iterations, from the checkpoint's when resuming.
///
/// # Errors
/// A transport or I/O failure; [`Interrupted`] after SIGINT/SIGTERM, once the checkpoint is
/// written.
pub fn iterate(
    config: &RunConfig,
    dir: &RunDir,
    plan: Plan,
    setup: &mut Setup,
    env: &AnyEnv,
    spec: &EnvSpec,
) -> Result<Trained> {
    let learner = &mut setup.learner;
    let resumed = setup.resumed.as_ref();
    let first_it = resumed.map_or(0, |m| m.iterations_done);
    let first_incarnation = resumed.map_or(0, |m| m.max_incarnation + 1);
    let run_id = new_run_id();
    // Every batch must have exactly the run's shape, whoever sent it.
    let expect = RolloutExpect {
        run_id,
        obs_dim: spec.obs_dim(),
        act_dim: spec.action_dim(),
        steps: config.actors.steps_per_env,
        envs: config.actors.envs_per_actor,
        discrete_actions: spec.action_space.discrete_n(),
        max_episode_steps: spec.max_episode_steps,
    };
    let signer = keys::learner_signer(config.transport.signing_key.as_deref())?;
    let public = signer.public();
    let key_file = dir.join("weights.pub");
    write_atomic(&key_file, |w| writeln!(w, "{public}"))?;
    // Actors started by a scheduler or a service read the run key here (`--run @FILE`).
    write_atomic(dir.join("run.key"), |w| writeln!(w, "{}", run_key(run_id)))?;
    tracing::info!(
        "weights are signed by key {public} (written to {}; remote actors pass it as --trust-key)",
        key_file.display()
    );
    let mut collector = start_collector(
        config,
        run_id,
        dir.root.clone(),
        first_incarnation,
        learner.policy(),
        learner.reward(),
        signer,
    )
    .context("starting the actors")?;
    let how = if config.actors.processes {
        format!(
            "{} actor processes (run {})",
            config.actors.local_actors(),
            run_key(run_id)
        )
    } else {
        format!("{} actor threads", plan.batches)
    };
    tracing::info!(
        "training {} on {} with {how}: {} batches × {} envs × {} steps = {} steps per iteration, {} iterations; {}",
        config.train.method,
        config.env.name.as_str(),
        plan.batches,
        config.actors.envs_per_actor,
        config.actors.steps_per_env,
        plan.steps_per_iteration,
        plan.iterations,
        match learner.terminal() {
            llpm_learner::TerminalValue::Absorb =>
                "a terminal state absorbs at the reward model's own reward".to_owned(),
            llpm_learner::TerminalValue::Constant(v) =>
                format!("terminal value {v:.3} (the termination's meaning)"),
        }
    );
    let (mut recorder, mut metrics) = match resumed {
        Some(_) => (
            TrainRecorder::create(&fresh_path(
                &dir.join(&format!("train-resumed-{first_it}.mcap")),
            ))?,
            MetricsCsv::resume(&dir.metrics(), first_it)?,
        ),
        None => (
            TrainRecorder::create(&dir.join("train.mcap"))?,
            MetricsCsv::create(&dir.metrics())?,
        ),
    };
    let mut tensorboard = TensorBoard::open(&dir.join("tensorboard"));
    let live = match &config.train.foxglove {
        Some(addr) => Some(crate::live_view::start_live_view(addr, "llpm train")?),
        None => None,
    };
    if let Some(live) = &live {
        recorder.serve_live(live)?;
    }
    if let Some(meta) = resumed {
        collector.continue_counters(meta.counters);
    }
    let mut pusher = match &config.push {
        Some(push) => Some(CarPusher::start(
            config,
            push,
            &format!("llpm train {}", dir.root.display()),
        )?),
        None => None,
    };
    let bar = progress::bar(
        (plan.iterations - first_it.min(plan.iterations)) as u64,
        "train",
    );
    // Off a terminal the bar is hidden: progress lines on stderr instead.
    let mut progress_log = ProgressLog::new(
        bar.is_hidden(),
        config.train.log_every,
        first_it,
        plan.iterations,
    );
    let start = Instant::now();
    let wall_offset = resumed.map_or(0.0, |m| m.wall_s);
    let wall = || wall_offset + start.elapsed().as_secs_f64();
    // The counters as of the last finished iteration: an interrupted gather may already
    // have counted batches of an iteration that never happened.
    let mut finished_counters = collector.settled_counters();
    let mut done = first_it;
    // Env steps trained so far: with `[actors] take = "all"` an iteration's batch grows with
    // the fleet, so they are counted, not derived from the plan.
    let mut env_steps = resumed.map_or(0, |m| m.env_steps);
    let mut interrupted = false;
    let slow_update = std::env::var(FAULT_SLOW_UPDATE_ENV)
        .ok()
        .and_then(|ms| ms.parse().ok())
        .map(Duration::from_millis);
    let mut phases = PhaseTimes::default();
    let loop_start = Instant::now();
    // Whether the current iteration's version went out at the end of the one before.
    let mut published = false;
    for it in first_it..plan.iterations {
        let version = it as u64;
        let mut laps = Laps::start();
        if !published {
            publish(&mut collector, &mut recorder, learner, version)?;
        }
        phases.publish_s += laps.lap();
        let waited_s = collector.counters().wait_s;
        let batches = match collector.gather(plan.batches, &expect) {
            Ok(b) => b,
            Err(IntakeError::Interrupted(_)) => {
                interrupted = true;
                break;
            }
            Err(err) => return Err(err.into()),
        };
        let gather_s = laps.lap();
        let stats = learner.step(&batches, version, it as f32 / plan.iterations as f32);
        let step_s = laps.lap();
        let ppo = learner.ppo().last_times();
        let ppo_s = ppo.prepare_s + ppo.epochs_s + ppo.finish_s;
        phases.advantages_s += ppo.prepare_s + ppo.finish_s;
        phases.update_s += ppo.epochs_s;
        phases.reward_s += (step_s - ppo_s).max(0.0);
        drop(batches);
        // The time `gather` spent waiting; the rest of it validated the batches.
        let wait_s = collector.counters().wait_s - waited_s;
        phases.collect_s += wait_s;
        phases.validate_s += (gather_s - wait_s).max(0.0);
        env_steps += stats.env_steps;
        if let Some(pause) = slow_update {
            std::thread::sleep(pause);
        }
        phases.record_s += laps.lap();
        // The next version goes out before the bookkeeping below (metrics, MCAP, a push, a
        // checkpoint), which then overlaps the actors' collection even when synchronous.
        published = it + 1 < plan.iterations && !collector.termination_requested();
        if published {
            publish(&mut collector, &mut recorder, learner, version + 1)?;
        }
        phases.publish_s += laps.lap();
        let row = metrics_row(
            it,
            &stats,
            &setup.scores,
            collector.counters(),
            env_steps,
            wall(),
        );
        metrics.row(&row)?;
        recorder.metrics(&row)?;
        phases.record_s += laps.lap();
        tensorboard.scalars(&row);
        phases.tensorboard_s += laps.lap();
        progress_log.after(&row);
        bar.inc(1);
        if stats.episodes.count > 0 {
            bar.set_message(format!("R {:.1}", stats.episodes.task_return));
        }
        done = it + 1;
        finished_counters = collector.settled_counters();
        if let Some(pusher) = pusher.as_mut() {
            let policy = learner.policy();
            pusher.after_iteration(
                done,
                plan.iterations,
                env,
                policy,
                &setup.scores,
                config.seed,
            )?;
        }
        let every = config.train.checkpoint_every;
        if every > 0 && done.is_multiple_of(every) && done != plan.iterations {
            let meta = checkpoint_meta(done, env_steps, &collector, finished_counters, wall());
            checkpoint::save(&dir.checkpoint(), learner, &meta)?;
        }
        phases.record_s += laps.lap();
        if done < plan.iterations && collector.termination_requested() {
            interrupted = true;
            break;
        }
    }
    phases.total_s = loop_start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let meta = checkpoint_meta(done, env_steps, &collector, finished_counters, wall());
    checkpoint::save(&dir.checkpoint(), learner, &meta)?;
    let counters = collector.shutdown(Duration::from_secs(10));
    if counters.wait_s > 0.0 {
        tracing::info!(
            "transport: {} batches accepted ({} remote), {} rejected, {} stale, {} lost, {} actor restarts, {} actor slots retired; the learner waited {:.1} s for rollouts at {:.1}% CPU; learner peak RSS {:.0} MB",
            counters.accepted,
            counters.accepted_remote,
            counters.rejected,
            counters.stale,
            counters.lost,
            counters.restarts,
            counters.retired,
            counters.wait_s,
            100.0 * counters.wait_cpu_s / counters.wait_s.max(1e-9),
            llpm_learner::process_stats::peak_rss_bytes().map_or(f64::NAN, |b| b as f64 / 1e6)
        );
    }
    recorder.finish(counters)?;
    metrics.finish()?;
    let pushes = pusher.map(CarPusher::finish).unwrap_or_default();
    if interrupted {
        tracing::warn!(
            "interrupted after iteration {done} of {}: checkpoint {:?}; continue with `llpm train --resume {}`",
            plan.iterations,
            dir.checkpoint(),
            dir.root.display()
        );
        return Err(Interrupted.into());
    }
    Ok(Trained {
        counters,
        env_steps,
        tensorboard,
        pushes,
        train_seconds: wall(),
        phases,
    })
}

/// Hands weights `version` of `learner` to the actors and records that it did.
fn publish(
    collector: &mut Collector,
    recorder: &mut TrainRecorder,
    learner: &Learner,
    version: u64,
) -> Result<()> {
    collector.publish(
        version,
        learner.policy(),
        learner.reward(),
        learner.reward_changed(),
    )?;
    recorder.weights(version, collector.counters())
}

fn checkpoint_meta(
    done: usize,
    env_steps: usize,
    collector: &Collector,
    counters: Counters,
    wall_s: f64,
) -> CheckpointMeta {
    CheckpointMeta {
        iterations_done: done,
        env_steps,
        max_incarnation: collector.max_incarnation(),
        counters,
        wall_s,
    }
}

/// The metrics row of iteration `it`.
fn metrics_row(
    it: usize,
    stats: &IterationStats,
    scores: &Scores,
    counters: Counters,
    env_steps: usize,
    wall_s: f64,
) -> MetricsRow {
    let disc = stats.discriminator;
    let disc_value =
        |f: fn(&llpm_proxy::GaifoStats) -> f32| disc.as_ref().map_or(f64::NAN, |d| f64::from(f(d)));
    let e = &stats.episodes;
    let p = &stats.ppo;
    MetricsRow {
        iteration: it as u64,
        env_steps: env_steps as u64,
        wall_s,
        fps: env_steps as f64 / wall_s,
        episodes: e.count as u64,
        reward_return: e.reward_return,
        task_return: e.task_return,
        normalized_score: normalized_score(e.task_return, scores),
        episode_length: e.length,
        pg_loss: f64::from(p.pg_loss),
        v_loss: f64::from(p.v_loss),
        entropy: f64::from(p.entropy),
        approx_kl: f64::from(p.approx_kl),
        clip_frac: f64::from(p.clip_frac),
        explained_var: f64::from(p.explained_var),
        lr: f64::from(p.lr),
        disc_loss: disc_value(|d| d.loss),
        disc_d_expert: disc_value(|d| d.d_expert),
        disc_d_learner: disc_value(|d| d.d_learner),
        batches_accepted: counters.accepted,
        batches_remote: counters.accepted_remote,
        batches_rejected: counters.rejected,
        batches_stale: counters.stale,
        actor_restarts: counters.restarts,
        actor_slots_retired: counters.retired,
        steps_used_fraction: counters.used_fraction(),
    }
}
