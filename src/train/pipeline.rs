//! The training run, top to bottom: expert data, reward model, PPO iterations over
//! in-process actor threads, final evaluation, files.

use std::io::Write;
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use llpm_actors::Actor;
use llpm_learner::{load_checkpoint, save_checkpoint, DiscriminatorSpec, Ppo};
use llpm_nn::{PolicyAction, TensorFile};
use llpm_proxy::{ExpertDataset, FitReport, RewardModel};
use llpm_sim::{derive_seed, ActionSpace, AnyEnv, Env};
use llpm_transport::{RolloutBatch, RolloutExpect, EPISODE_RECORD};

use serde::Serialize;

use super::evaluate::{evaluate_policy, normalized_score, reference_scores};
use super::metrics::MetricsCsv;
use super::reward_setup::{build_reward, terminal_value, ExpertSource};
use crate::config::{Method, RunConfig, Scores};
use crate::episodes::EpisodeSummary;
use crate::expert::demonstrations;
use crate::files::{fresh_path, write_atomic};
use crate::progress;
use crate::report::plots;
use crate::runtime::Interrupted;
use crate::runtime::{actor_seed, run_key, Collector, Counters, WeightsParts};
use crate::train::record::TrainRecorder;

/// RNG streams of the run (env and actor streams are derived inside their crates).
const LEARNER_STREAM: u64 = 10;
const EVAL_STREAM: u64 = 11;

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
    /// The reference returns of the normalized score.
    pub scores: Scores,
    /// Final deterministic evaluation of the policy on the task reward.
    pub eval: EpisodeSummary,
    /// Normalized score of the evaluation's mean task return.
    pub normalized_score: f64,
    /// The proxy fit, for fitted methods.
    pub fit: Option<FitReport>,
    /// Counts and waiting time of the transport (zero for actor threads).
    pub transport: Counters,
}

/// What a checkpoint's metadata records besides the learner's state.
#[derive(Debug, Clone, Serialize, serde::Deserialize)]
struct CheckpointMeta {
    /// PPO iterations completed.
    iterations_done: usize,
    /// Env steps trained so far.
    env_steps: usize,
    /// The highest actor incarnation used (a resumed run starts above it).
    max_incarnation: u32,
    /// The transport's counts.
    counters: Counters,
    /// Wall seconds of the training loop so far (metrics.csv continues from them).
    #[serde(default)]
    wall_s: f64,
}

/// Where a run starts from.
#[derive(Debug, Clone)]
pub enum Start {
    /// A new run with expert data from this source.
    New(ExpertSource),
    /// Continue the run in `run_dir` from `checkpoints/latest.safetensors` (its config,
    /// expert data and proxy are read from the run directory).
    Resume,
}

/// The checkpoint of a run directory.
pub fn checkpoint_path(run_dir: &Path) -> std::path::PathBuf {
    run_dir.join("checkpoints/latest.safetensors")
}

/// Runs a whole training run into `run_dir` (created if needed), or resumes it.
///
/// # Errors
/// Bad configuration, unreadable expert data, a degenerate proxy fit, or I/O failures, each
/// with the file or table named; [`Interrupted`] after SIGINT/SIGTERM (a checkpoint was
/// written first).
pub fn train(config: &RunConfig, start: &Start, run_dir: &Path) -> Result<TrainSummary> {
    std::fs::create_dir_all(run_dir).with_context(|| format!("creating {run_dir:?}"))?;
    config.env.validate().context("invalid [env] table")?;
    let resume = matches!(start, Start::Resume);
    if !resume {
        let resolved = toml::to_string(config).context("serialising the resolved config")?;
        write_atomic(&run_dir.join("config.toml"), |w| {
            Ok(w.write_all(resolved.as_bytes())?)
        })?;
    }

    let env = AnyEnv::from_config(&config.env).context("building the env")?;
    let spec = env.spec().clone();
    let method = config.train.method;
    let k = config.train.trajectories;

    // 1. Expert demonstrations (state only).
    let saved_expert = run_dir.join("expert/observations.npz");
    let dataset = match start {
        Start::Resume => ExpertDataset::read(&saved_expert)
            .with_context(|| format!("reading the run's expert data {saved_expert:?}"))?,
        Start::New(ExpertSource::BuiltIn) => demonstrations(&env, config.seed, k, false, || {})?.0,
        Start::New(ExpertSource::Path(path)) => {
            let all = ExpertDataset::read(path)
                .with_context(|| format!("reading expert data {path:?}"))?;
            all.expect_obs_dim(spec.obs_dim(), path)?;
            all.take_trajectories(k)
                .with_context(|| format!("taking {k} trajectories of {path:?}"))?
        }
    };
    if !resume {
        std::fs::create_dir_all(run_dir.join("expert"))?;
        dataset.write(
            &saved_expert,
            llpm_proxy::DatasetFormat::Npz,
            &spec.obs_names,
        )?;
    }

    // 2. The reward model (a resumed run reads its fitted proxy back).
    let proxy_path = run_dir.join("proxy.safetensors");
    let (mut reward, mut discriminator, fit) = if resume && method.proxy_method().is_some() {
        let file = TensorFile::open(&proxy_path)
            .with_context(|| format!("reading the run's proxy {proxy_path:?}"))?;
        (RewardModel::read_from(&file)?, None, None)
    } else {
        build_reward(config, &spec, &dataset)?
    };
    if let Some(report) = &fit {
        tracing::info!(
            "{} fit: V(s*) = {:.4}, V on expert states in [{:.4}, {:.4}], V decreases on {:.1}% of moving transitions ({:.1}% settled), c = {:.4}",
            method.as_str(),
            report.v_goal,
            report.v_min,
            report.v_max,
            report.descending_fraction * 100.0,
            report.settled_fraction * 100.0,
            report.c
        );
    }
    if !matches!(reward, RewardModel::Task) && !resume {
        let mut file = TensorFile::new();
        reward.write_to(&mut file)?;
        file.save(&proxy_path)?;
    }
    let scores = match &config.scores {
        Some(s) => s.clone(),
        None => reference_scores(&env, config.train.eval_episodes, config.seed)?,
    };

    // 3. PPO over actor threads.
    let action = match &spec.action_space {
        ActionSpace::Discrete { n } => PolicyAction::Discrete { n: *n },
        ActionSpace::Continuous { low, .. } => PolicyAction::Continuous { act_dim: low.len() },
    };
    let mut ppo_config = config.ppo.clone();
    if method == Method::Gaifo {
        ppo_config.ent_coef = 0.0; // GAIfO trains without entropy bonus, as the paper does.
    }
    let gamma = ppo_config.gamma;
    let checkpoint = checkpoint_path(run_dir);
    std::fs::create_dir_all(run_dir.join("checkpoints"))?;
    let (mut ppo, done) = if resume {
        let spec_disc = discriminator.as_ref().map(|_| DiscriminatorSpec {
            dataset: &dataset,
            config: config.gaifo.clone(),
        });
        let ck = load_checkpoint(&checkpoint, spec.obs_dim(), action, ppo_config, spec_disc)?;
        let meta: CheckpointMeta = serde_json::from_str(&ck.meta_json)
            .with_context(|| format!("{checkpoint:?}: bad llpm.checkpoint.meta"))?;
        if let Some(disc) = ck.disc {
            reward = RewardModel::Gaifo(disc.reward().clone());
            discriminator = Some(disc);
        }
        tracing::info!(
            "resuming {run_dir:?} after iteration {} ({} env steps)",
            meta.iterations_done,
            meta.env_steps
        );
        (ck.ppo, Some(meta))
    } else {
        let ppo = Ppo::new(
            spec.obs_dim(),
            action,
            ppo_config,
            derive_seed(config.seed, LEARNER_STREAM, 0),
        );
        (ppo, None)
    };
    let first_it = done.as_ref().map_or(0, |m| m.iterations_done);
    let first_incarnation = done.as_ref().map_or(0, |m| m.max_incarnation + 1);
    let n_actors = match config.actors.actors {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    if config.actors.envs_per_actor == 0 || config.actors.steps_per_env == 0 {
        bail!("[actors] envs_per_actor and steps_per_env must be at least 1");
    }
    let (e, t) = (config.actors.envs_per_actor, config.actors.steps_per_env);
    let steps_per_iter = n_actors * e * t;
    let iterations = config.train.total_steps.div_ceil(steps_per_iter).max(1);
    let terminal = terminal_value(&reward, spec.termination, gamma);
    let run_id = new_run_id();
    let expect = RolloutExpect {
        run_id,
        obs_dim: spec.obs_dim(),
        act_dim: spec.action_dim(),
    };
    let local = match config.actors.local {
        0 => n_actors,
        n => n,
    };
    let mut collector = if config.actors.processes {
        let parts = WeightsParts::new(config, &ppo.policy, &reward)?;
        Collector::processes(
            config,
            run_id,
            local,
            run_dir.to_path_buf(),
            first_incarnation,
            parts,
        )
        .context("starting the actor processes")?
    } else {
        let actors = (0..n_actors)
            .map(|i| {
                Actor::new(
                    i as u32,
                    &config.env,
                    e,
                    t,
                    actor_seed(config.seed, first_incarnation),
                    ppo.policy.clone(),
                    reward.clone(),
                )
            })
            .collect::<Result<Vec<_>, _>>()?;
        Collector::threads(actors, run_id, first_incarnation)
    };
    let how = if config.actors.processes {
        format!("{local} actor processes (run {})", run_key(run_id))
    } else {
        format!("{n_actors} actor threads")
    };
    tracing::info!(
        "training {} on {} with {how}: {n_actors} batches × {e} envs × {t} steps = {steps_per_iter} steps per iteration, {iterations} iterations; terminal value {terminal:.3}",
        method.as_str(),
        spec.name
    );
    let (mut recorder, mut metrics) = if resume {
        (
            TrainRecorder::create(&fresh_path(
                &run_dir.join(format!("train-resumed-{first_it}.mcap")),
            ))?,
            MetricsCsv::resume(&run_dir.join("metrics.csv"), first_it)?,
        )
    } else {
        (
            TrainRecorder::create(&run_dir.join("train.mcap"))?,
            MetricsCsv::create(&run_dir.join("metrics.csv"))?,
        )
    };
    let bar = progress::bar((iterations - first_it.min(iterations)) as u64, "train");
    let start = Instant::now();
    let (mut learner_s, mut learner_next) = (Vec::new(), Vec::new());
    let mut reward_changed = true;
    let mut done_its = first_it;
    if let Some(meta) = &done {
        collector.continue_counters(meta.counters);
    }
    let wall_offset = done.as_ref().map_or(0.0, |m| m.wall_s);
    // The counters as of the last finished iteration: an interrupted gather may already
    // have counted batches of an iteration that never happened.
    let mut finished_counters = collector.counters();
    let save = |ppo: &Ppo,
                disc: Option<&llpm_proxy::Discriminator>,
                done: usize,
                c: &Collector,
                counters: Counters| {
        let meta = CheckpointMeta {
            iterations_done: done,
            env_steps: done * steps_per_iter,
            max_incarnation: c.max_incarnation(),
            counters,
            wall_s: wall_offset + start.elapsed().as_secs_f64(),
        };
        save_checkpoint(&checkpoint, ppo, disc, &serde_json::to_string(&meta)?)
            .with_context(|| format!("writing the checkpoint {checkpoint:?}"))
    };
    let mut interrupted = false;
    for it in first_it..iterations {
        let version = it as u64;
        collector.publish(version, &ppo.policy, &reward, reward_changed)?;
        recorder.weights(version, collector.counters())?;
        let batches = match collector.gather(n_actors, &expect) {
            Ok(b) => b,
            Err(err) if err.is::<Interrupted>() => {
                interrupted = true;
                break;
            }
            Err(err) => return Err(err),
        };
        let env_steps_batch: usize = batches
            .iter()
            .map(|b| b.layout().steps * b.layout().envs)
            .sum();
        debug_assert_eq!(env_steps_batch, steps_per_iter);

        let disc_stats = match &mut discriminator {
            Some(disc) => {
                learner_transitions(&batches, &mut learner_s, &mut learner_next);
                Some(disc.update(&learner_s, &learner_next))
            }
            None => None,
        };
        let stats = ppo.update(&batches, terminal, it as f32 / iterations as f32);

        // Episodes that ended in this iteration.
        let (mut n_ep, mut task_ret, mut rew_ret, mut len) = (0usize, 0.0, 0.0, 0.0);
        for batch in &batches {
            for rec in batch.episodes().chunks_exact(EPISODE_RECORD) {
                n_ep += 1;
                task_ret += f64::from(rec[0]);
                len += f64::from(rec[1]);
                rew_ret += f64::from(rec[2]);
            }
        }
        drop(batches);
        let counters = collector.counters();
        let mean = |x: f64| if n_ep > 0 { x / n_ep as f64 } else { f64::NAN };
        let wall = wall_offset + start.elapsed().as_secs_f64();
        let env_steps = (it + 1) * steps_per_iter;
        let d = disc_stats.unwrap_or_default();
        let nan_if = |v: f32| {
            if discriminator.is_some() {
                f64::from(v)
            } else {
                f64::NAN
            }
        };
        let row = [
            it as f64,
            env_steps as f64,
            wall,
            env_steps as f64 / wall,
            n_ep as f64,
            mean(rew_ret),
            mean(task_ret),
            normalized_score(mean(task_ret), &scores),
            mean(len),
            f64::from(stats.pg_loss),
            f64::from(stats.v_loss),
            f64::from(stats.entropy),
            f64::from(stats.approx_kl),
            f64::from(stats.clip_frac),
            f64::from(stats.explained_var),
            f64::from(stats.lr),
            nan_if(d.loss),
            nan_if(d.d_expert),
            nan_if(d.d_learner),
            counters.accepted as f64,
            counters.accepted_remote as f64,
            counters.rejected as f64,
            counters.stale as f64,
            counters.restarts as f64,
        ];
        metrics.row(&row)?;
        recorder.metrics(&row)?;
        bar.inc(1);
        if n_ep > 0 {
            bar.set_message(format!("R {:.1}", mean(task_ret)));
        }

        // The next weights version.
        reward_changed = false;
        if let Some(disc) = &discriminator {
            reward = RewardModel::Gaifo(disc.reward().clone());
            reward_changed = true;
        }
        done_its = it + 1;
        finished_counters = collector.counters();
        let every = config.train.checkpoint_every;
        let last = done_its == iterations;
        if every > 0 && done_its % every == 0 && !last {
            save(
                &ppo,
                discriminator.as_ref(),
                done_its,
                &collector,
                finished_counters,
            )?;
        }
        if done_its < iterations && collector.termination_requested() {
            interrupted = true;
            break;
        }
    }
    bar.finish_and_clear();
    save(
        &ppo,
        discriminator.as_ref(),
        done_its,
        &collector,
        finished_counters,
    )?;
    let counters = collector.shutdown(Duration::from_secs(10));
    if counters.wait_s > 0.0 {
        tracing::info!(
            "transport: {} batches accepted ({} remote), {} rejected, {} stale, {} lost, {} actor restarts; the learner waited {:.1} s for rollouts at {:.1}% CPU",
            counters.accepted,
            counters.accepted_remote,
            counters.rejected,
            counters.stale,
            counters.lost,
            counters.restarts,
            counters.wait_s,
            100.0 * counters.wait_cpu_s / counters.wait_s.max(1e-9)
        );
    }
    recorder.finish(counters)?;
    metrics.finish()?;
    if interrupted {
        tracing::warn!(
            "interrupted after iteration {done_its} of {iterations}: checkpoint {checkpoint:?}; continue with `llpm train --resume {}`",
            run_dir.display()
        );
        return Err(Interrupted.into());
    }
    let train_seconds = wall_offset + start.elapsed().as_secs_f64();

    // 4. The policy and its evaluation on the task reward.
    ppo.policy.save(
        run_dir.join("policy.safetensors"),
        &[("llpm.env", &spec.name), ("llpm.method", method.as_str())],
    )?;
    let episodes = evaluate_policy(
        &env,
        &ppo.policy,
        config.train.eval_episodes,
        derive_seed(config.seed, EVAL_STREAM, 0),
    )?;
    let eval = EpisodeSummary::of(&spec, &episodes);
    let summary = TrainSummary {
        env: spec.name.clone(),
        method: method.as_str(),
        seed: config.seed,
        trajectories: dataset.num_trajectories(),
        env_steps: iterations * steps_per_iter,
        iterations,
        train_seconds,
        normalized_score: normalized_score(eval.task_return.mean, &scores),
        scores,
        eval,
        fit,
        transport: counters,
    };
    let curve = run_dir.join("plots/learning_curve.png");
    let title = format!("{} on {}, seed {}", method.as_str(), spec.name, config.seed);
    if let Err(err) = plots::learning_curve(&run_dir.join("metrics.csv"), &curve, &title) {
        tracing::warn!("no learning-curve plot: {err:#}");
    }
    if let RewardModel::Proxy(p) = &reward {
        let out = run_dir.join("plots/landscape.png");
        if let Err(err) = plots::landscape_of_env(&p.model, &dataset, &spec, &out) {
            tracing::warn!("no landscape plot: {err:#}");
        }
    }
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomic(&run_dir.join("summary.json"), |w| {
        w.write_all(json.as_bytes())?;
        Ok(w.write_all(b"\n")?)
    })?;
    Ok(summary)
}

/// The learner's transitions `(s, s')` of the iteration, `s'` being the final observation
/// where an episode ended, for the GAIfO discriminator.
fn learner_transitions(batches: &[RolloutBatch<'_>], s: &mut Vec<f32>, next: &mut Vec<f32>) {
    s.clear();
    next.clear();
    for batch in batches {
        let l = batch.layout();
        let (te, d) = (l.steps * l.envs, l.obs_dim);
        s.extend_from_slice(&batch.obs()[..te * d]);
        next.extend_from_slice(&batch.obs()[l.envs * d..]);
        let base = next.len() - te * d;
        for i in 0..te {
            if batch.terminated()[i] != 0.0 || batch.truncated()[i] != 0.0 {
                next[base + i * d..base + (i + 1) * d]
                    .copy_from_slice(&batch.final_obs()[i * d..(i + 1) * d]);
            }
        }
    }
}

/// A run id unique on this host and across hosts with high probability: time, process id
/// and a counter, mixed. It names the run's services and keys; it never affects numbers.
fn new_run_id() -> u64 {
    use std::sync::atomic::{AtomicU64, Ordering};
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    derive_seed(nanos, u64::from(std::process::id()), n)
}
