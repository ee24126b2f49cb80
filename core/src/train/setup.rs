//! Stage 2 of a training run: the reward model (fitted, or read back when resuming), the
//! reference scores, the learner (new, or restored from the checkpoint) and the plan of
//! iterations.

use anyhow::{Context, Result};
use llpm_learner::{load_checkpoint, DiscriminatorSpec, Learner, Ppo, TerminalValue};
use llpm_nn::{PolicyAction, TensorFile};
use llpm_proxy::{BuiltReward, ExpertDataset, FitReport, FitTask, RewardModel, Terminal};
use llpm_sim::{derive_seed, streams, ActionSpace, EnvSpec, TerminationMeaning};

use super::checkpoint::CheckpointMeta;
use super::evaluate::reference_scores;
use super::run_dir::{Prepared, RunDir, Start};
use crate::config::{RunConfig, Scores, TerminalTreatment};

/// How many iterations of how many steps a run trains for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Plan {
    /// Batches (one per actor) per iteration.
    pub batches: usize,
    /// Env steps per iteration.
    pub steps_per_iteration: usize,
    /// Iterations of the whole run.
    pub iterations: usize,
}

impl Plan {
    /// The plan of `config`: `train.total_steps` rounded up to whole iterations.
    pub fn of(config: &RunConfig) -> Self {
        let steps_per_iteration = config.actors.steps_per_iteration();
        Self {
            batches: config.actors.batches_per_iteration(),
            steps_per_iteration,
            iterations: config
                .train
                .total_steps
                .div_ceil(steps_per_iteration)
                .max(1),
        }
    }
}

/// What stage 2 leaves for the next.
pub struct Setup {
    /// The learner, ready for its next step.
    pub learner: Learner,
    /// The fit, for a new run of a fitted method.
    pub fit: Option<FitReport>,
    /// The reference returns of the normalized score.
    pub scores: Scores,
    /// The checkpoint's record, when resuming.
    pub resumed: Option<CheckpointMeta>,
}

/// The reward of `config.train.method` built from `dataset` for an env of `spec`: a fitted
/// proxy, a fresh GAIfO discriminator, or the task reward.
///
/// # Errors
/// A failed or degenerate fit, with the method named.
pub fn build_reward(
    config: &RunConfig,
    spec: &EnvSpec,
    dataset: &ExpertDataset,
) -> Result<BuiltReward> {
    let method = config.train.method;
    let task = FitTask {
        dataset,
        goal: &spec.goal_obs,
        dt_s: spec.dt_s,
        final_is_goal: spec.termination == TerminationMeaning::Success,
    };
    llpm_proxy::build_reward(
        method,
        task,
        &config.proxy,
        &config.gaifo,
        config.seed,
        config.seed ^ streams::GAIFO_DISCRIMINATOR_SEED_XOR,
    )
    .with_context(|| format!("fitting the {method} proxy"))
}

/// The reward model, the scores and the learner of the run.
///
/// # Errors
/// A failed fit, an unreadable proxy or checkpoint, or I/O failures, with the file named.
pub fn setup(
    config: &RunConfig,
    start: &Start,
    dir: &RunDir,
    prepared: &Prepared,
) -> Result<Setup> {
    let Prepared { env, spec, dataset } = prepared;
    let method = config.train.method;
    let resume = matches!(start, Start::Resume);
    // The reward model: a resumed run reads its fitted proxy back.
    let built = if resume && method.proxy_method().is_some() {
        let path = dir.proxy();
        let file =
            TensorFile::open(&path).with_context(|| format!("reading the run's proxy {path:?}"))?;
        BuiltReward {
            reward: RewardModel::read_from(&file)?,
            discriminator: None,
            fit: None,
        }
    } else {
        build_reward(config, spec, dataset)?
    };
    if let Some(r) = &built.fit {
        tracing::info!(
            "{method} fit: V(s*) = {:.4}, V on expert states in [{:.4}, {:.4}], V decreases on {:.1}% of moving transitions ({:.1}% settled), c = {:.4}",
            r.v_goal,
            r.v_min,
            r.v_max,
            r.descending_fraction * 100.0,
            r.settled_fraction * 100.0,
            r.c
        );
        if let Some(reason) = &r.degenerate {
            tracing::warn!(
                "{reason}; llpm-paper trains on it anyway, as the paper's method would (llpm would refuse it)"
            );
        }
    }
    if !matches!(built.reward, RewardModel::Task) && !resume {
        let mut file = TensorFile::new();
        built.reward.write_to(&mut file)?;
        file.save(dir.proxy())?;
    }
    let scores = match &config.scores {
        Some(s) => s.clone(),
        None => reference_scores(env, config.train.eval_episodes, config.seed)?,
    };
    let (mut learner, resumed) = learner(
        config,
        spec,
        dataset,
        built.reward,
        built.discriminator,
        resume.then_some(dir),
    )?;
    // What a forged batch could still put into the running normaliser is bounded by the
    // env's observation ranges (batches outside them are refused on receipt).
    learner.clip_observations_to(crate::runtime::obs_range(config, spec.obs_dim()));
    Ok(Setup {
        learner,
        fit: built.fit,
        scores,
        resumed,
    })
}

/// A new learner, or with `resume_from` the one of the run's checkpoint.
fn learner(
    config: &RunConfig,
    spec: &EnvSpec,
    dataset: &ExpertDataset,
    reward: RewardModel,
    discriminator: Option<llpm_proxy::Discriminator>,
    resume_from: Option<&RunDir>,
) -> Result<(Learner, Option<CheckpointMeta>)> {
    let action = match &spec.action_space {
        ActionSpace::Discrete { n } => PolicyAction::Discrete { n: *n },
        ActionSpace::Continuous { low, .. } => PolicyAction::Continuous { act_dim: low.len() },
    };
    let mut ppo_config = config.ppo.clone();
    if !config.train.method.entropy_bonus() {
        ppo_config.ent_coef = 0.0;
    }
    let terminal = match spec.termination {
        TerminationMeaning::Success => Terminal::Goal,
        TerminationMeaning::Failure => Terminal::Failure,
    };
    let terminal_value = match config.train.terminal {
        TerminalTreatment::Absorb => TerminalValue::Absorb,
        TerminalTreatment::Meaning => {
            TerminalValue::Constant(reward.terminal_value(terminal, ppo_config.gamma))
        }
    };
    let Some(dir) = resume_from else {
        let seed = derive_seed(config.seed, streams::LEARNER_STREAM, 0);
        let ppo = Ppo::new(spec.obs_dim(), action, ppo_config, seed);
        return Ok((
            Learner::new(ppo, discriminator, reward, terminal_value),
            None,
        ));
    };
    let path = dir.checkpoint();
    let spec_disc = discriminator.as_ref().map(|_| DiscriminatorSpec {
        dataset,
        config: config.gaifo.clone(),
    });
    let ck = load_checkpoint(&path, spec.obs_dim(), action, ppo_config, spec_disc)?;
    let meta: CheckpointMeta = serde_json::from_str(&ck.meta_json)
        .with_context(|| format!("{path:?}: bad llpm.checkpoint.meta"))?;
    tracing::info!(
        "resuming {:?} after iteration {} ({} env steps)",
        dir.root,
        meta.iterations_done,
        meta.env_steps
    );
    let discriminator = ck.disc.or(discriminator);
    let learner = Learner::new(ck.ppo, discriminator, reward, terminal_value);
    Ok((learner, Some(meta)))
}
