//! [`Learner`]: the learner's role, as Acme names it — `step(batches) -> IterationStats`.
//! One step takes an iteration's validated rollout batches, trains the GAIfO discriminator
//! on them (for GAIfO), then runs the PPO update; the wiring around it (run directory,
//! transport, checkpoints, plots) lives with the caller.

use llpm_nn::Policy;
use llpm_proxy::{Discriminator, GaifoStats, RewardModel};
use llpm_transport::{RolloutBatch, EPISODE_RECORD};

use crate::ppo::{Ppo, PpoStats};

/// The episodes that ended in one iteration's batches.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct EpisodeStats {
    /// How many ended.
    pub count: usize,
    /// Mean task return (NaN when none ended).
    pub task_return: f64,
    /// Mean return of the optimised reward (NaN when none ended).
    pub reward_return: f64,
    /// Mean length in steps (NaN when none ended).
    pub length: f64,
}

impl EpisodeStats {
    /// Sums the episode records of `batches` (in batch order).
    pub fn of(batches: &[RolloutBatch<'_>]) -> Self {
        let (mut count, mut task, mut reward, mut length) = (0usize, 0.0, 0.0, 0.0);
        for batch in batches {
            for rec in batch.episodes().chunks_exact(EPISODE_RECORD) {
                count += 1;
                task += f64::from(rec[0]);
                length += f64::from(rec[1]);
                reward += f64::from(rec[2]);
            }
        }
        let mean = |x: f64| {
            if count > 0 {
                x / count as f64
            } else {
                f64::NAN
            }
        };
        Self {
            count,
            task_return: mean(task),
            reward_return: mean(reward),
            length: mean(length),
        }
    }
}

/// What one learner step did.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct IterationStats {
    /// The PPO update.
    pub ppo: PpoStats,
    /// The discriminator update, for GAIfO.
    pub discriminator: Option<GaifoStats>,
    /// The episodes that ended in the batches.
    pub episodes: EpisodeStats,
    /// Env steps in the batches.
    pub env_steps: usize,
}

/// The learner: PPO and, for GAIfO, the discriminator whose reward the actors use.
#[derive(Debug)]
pub struct Learner {
    ppo: Ppo,
    discriminator: Option<Discriminator>,
    reward: RewardModel,
    reward_changed: bool,
    terminal_value: f32,
    learner_s: Vec<f32>,
    learner_next: Vec<f32>,
}

impl Learner {
    /// A learner training `ppo` for actors that use `reward`; with a `discriminator`
    /// (GAIfO) the reward becomes the discriminator's after every step. `terminal_value`
    /// is the value of a terminal state in GAE (see [`RewardModel::terminal_value`]).
    pub fn new(
        ppo: Ppo,
        discriminator: Option<Discriminator>,
        reward: RewardModel,
        terminal_value: f32,
    ) -> Self {
        let reward = match &discriminator {
            Some(disc) => RewardModel::Gaifo(disc.reward().clone()),
            None => reward,
        };
        Self {
            ppo,
            discriminator,
            reward,
            reward_changed: true,
            terminal_value,
            learner_s: Vec::new(),
            learner_next: Vec::new(),
        }
    }

    /// One iteration on `batches`, collected with the current policy `version` or with an
    /// older one whose log-probabilities they carry; `progress` in [0, 1] is the fraction of
    /// the run done, for learning-rate annealing.
    pub fn step(
        &mut self,
        batches: &[RolloutBatch<'_>],
        version: u64,
        progress: f32,
    ) -> IterationStats {
        let discriminator = match &mut self.discriminator {
            Some(disc) => {
                learner_transitions(batches, &mut self.learner_s, &mut self.learner_next);
                Some(disc.update(&self.learner_s, &self.learner_next))
            }
            None => None,
        };
        let ppo = self
            .ppo
            .update(batches, version, self.terminal_value, progress);
        if let Some(disc) = &self.discriminator {
            self.reward = RewardModel::Gaifo(disc.reward().clone());
        }
        self.reward_changed = self.discriminator.is_some();
        IterationStats {
            ppo,
            discriminator,
            episodes: EpisodeStats::of(batches),
            env_steps: batches
                .iter()
                .map(|b| b.layout().steps * b.layout().envs)
                .sum(),
        }
    }

    /// The policy being trained.
    pub fn policy(&self) -> &Policy {
        &self.ppo.policy
    }

    /// The reward model the actors are to use with the current policy.
    pub fn reward(&self) -> &RewardModel {
        &self.reward
    }

    /// Whether [`Learner::reward`] changed since the last step (always at the start).
    pub fn reward_changed(&self) -> bool {
        self.reward_changed
    }

    /// The PPO learner (for checkpoints).
    pub fn ppo(&self) -> &Ppo {
        &self.ppo
    }

    /// The GAIfO discriminator, if this learner trains one (for checkpoints).
    pub fn discriminator(&self) -> Option<&Discriminator> {
        self.discriminator.as_ref()
    }

    /// The value of a terminal state this learner bootstraps with.
    pub fn terminal_value(&self) -> f32 {
        self.terminal_value
    }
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
