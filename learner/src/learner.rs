//! [`Learner`]: the learner's role, as Acme names it — `step(batches) -> IterationStats`.
//! One step takes an iteration's validated rollout batches, trains the GAIfO discriminator
//! on them (for GAIfO: every `update_every`-th iteration, and its reward normalisation every
//! iteration), then runs the PPO update; the wiring around it (run directory,
//! transport, checkpoints, plots) lives with the caller.

use llpm_nn::Policy;
use llpm_proxy::{Discriminator, GaifoStats, RewardModel, RewardScratch};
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
    /// The discriminator update, for GAIfO in an iteration where it trained.
    pub discriminator: Option<GaifoStats>,
    /// The episodes that ended in the batches.
    pub episodes: EpisodeStats,
    /// Env steps in the batches.
    pub env_steps: usize,
}

/// What the state an episode terminated in is worth to GAE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerminalValue {
    /// State-only: the terminal state absorbs, repeating for ever with the reward model's
    /// own reward at it, `r(s_T, s_T) / (1 − γ)`; nothing of the env's success test is used.
    /// The task reward absorbs at 0.
    Absorb,
    /// The same value for every terminal state: what the env's termination meaning implies
    /// ([`RewardModel::terminal_value`]: a goal at the model's greatest reward, a failure at
    /// its least).
    Constant(f32),
}

/// The learner: PPO and, for GAIfO, the discriminator whose reward the actors use.
#[derive(Debug)]
pub struct Learner {
    ppo: Ppo,
    discriminator: Option<Discriminator>,
    reward: RewardModel,
    reward_changed: bool,
    terminal: TerminalValue,
    terminal_values: Vec<f32>,
    one_reward: RewardScratch,
    learner_s: Vec<f32>,
    learner_next: Vec<f32>,
}

impl Learner {
    /// A learner training `ppo` for actors that use `reward`; with a `discriminator`
    /// (GAIfO) the reward becomes the discriminator's after every step. `terminal` is what a
    /// terminal state is worth in GAE.
    pub fn new(
        ppo: Ppo,
        discriminator: Option<Discriminator>,
        reward: RewardModel,
        terminal: TerminalValue,
    ) -> Self {
        let reward = match &discriminator {
            Some(disc) => RewardModel::Gaifo(disc.reward().clone()),
            None => reward,
        };
        Self {
            one_reward: reward.scratch(1),
            ppo,
            discriminator,
            reward,
            reward_changed: true,
            terminal,
            terminal_values: Vec::new(),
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
                disc.iteration(&self.learner_s, &self.learner_next)
            }
            None => None,
        };
        // With the reward model the batches were collected with (GAIfO's changes below).
        let mut terminal_values = std::mem::take(&mut self.terminal_values);
        self.terminal_values_into(batches, &mut terminal_values);
        let ppo = self
            .ppo
            .update(batches, version, &terminal_values, progress);
        self.terminal_values = terminal_values;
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

    /// Clips observations to `ranges` (one `(low, high)` per entry) before they reach the
    /// running normaliser: see [`Ppo::clip_observations_to`].
    ///
    /// # Panics
    /// If `ranges` is neither empty nor one per observation entry.
    pub fn clip_observations_to(&mut self, ranges: Vec<(f32, f32)>) {
        self.ppo.clip_observations_to(ranges);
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

    /// What a terminal state is worth to this learner.
    pub fn terminal(&self) -> TerminalValue {
        self.terminal
    }

    /// The value of each step's terminal state, for every step of `batches` in order
    /// (`Σ T·E`; 0 where no episode terminated), into `out`.
    pub fn terminal_values_into(&mut self, batches: &[RolloutBatch<'_>], out: &mut Vec<f32>) {
        out.clear();
        let gamma = self.ppo.config.gamma;
        for batch in batches {
            let l = batch.layout();
            let (te, d) = (l.steps * l.envs, l.obs_dim);
            let base = out.len();
            out.resize(base + te, 0.0);
            for i in 0..te {
                if batch.terminated()[i] == 0.0 {
                    continue;
                }
                out[base + i] = match self.terminal {
                    TerminalValue::Constant(v) => v,
                    TerminalValue::Absorb => {
                        let s_t = &batch.final_obs()[i * d..(i + 1) * d];
                        let mut r = [0.0f32];
                        self.reward
                            .rewards_into(s_t, s_t, &[0.0], &mut self.one_reward, &mut r);
                        r[0] / (1.0 - gamma)
                    }
                };
            }
        }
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

#[cfg(test)]
mod tests {
    use llpm_nn::PolicyAction;
    use llpm_proxy::{ExpertDataset, GaifoConfig};
    use llpm_transport::{RolloutBatchMut, RolloutExpect, RolloutHeader, RolloutLayout};

    use super::*;
    use crate::PpoConfig;

    const OBS: usize = 3;

    /// A 4 × 2 rollout whose steps 1 (env 0) and 6 (env 1) terminate, in final observations
    /// that differ.
    fn rollout() -> (RolloutHeader, Vec<f32>) {
        let layout = RolloutLayout {
            steps: 4,
            envs: 2,
            obs_dim: OBS,
            act_dim: 1,
        };
        let mut body = vec![0.0; layout.body_len()];
        let b = RolloutBatchMut::new(&mut body, &layout);
        for (i, v) in b.obs.iter_mut().enumerate() {
            *v = (i as f32 * 0.37).sin();
        }
        for i in [1, 6] {
            b.terminated[i] = 1.0;
            for (k, v) in b.final_obs[i * OBS..(i + 1) * OBS].iter_mut().enumerate() {
                *v = 0.5 * i as f32 - k as f32;
            }
        }
        b.episodes[..6].copy_from_slice(&[0.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
        let mut header = RolloutHeader::new(1, 0, 0, layout);
        header.episode_count = 2;
        (header, body)
    }

    fn learner(terminal: TerminalValue) -> Learner {
        let obs: Vec<f32> = (0..40 * OBS).map(|i| (i as f32 * 0.61).cos()).collect();
        let data = ExpertDataset::new(obs, OBS, vec![10; 4]).unwrap();
        let config = GaifoConfig {
            hidden: vec![8],
            ..GaifoConfig::default()
        };
        let disc = Discriminator::new(&data, config, 3);
        let reward = RewardModel::Gaifo(disc.reward().clone());
        let ppo_config = PpoConfig {
            hidden: vec![8],
            ..PpoConfig::default()
        };
        let ppo = Ppo::new(OBS, PolicyAction::Continuous { act_dim: 1 }, ppo_config, 1);
        Learner::new(ppo, None, reward, terminal)
    }

    /// What [`rollout`]'s batch is expected to hold.
    fn rollout_expect() -> RolloutExpect {
        RolloutExpect {
            run_id: 1,
            obs_dim: OBS,
            act_dim: 1,
            steps: 4,
            envs: 2,
            discrete_actions: None,
            max_episode_steps: 1000,
        }
    }

    #[test]
    fn the_discriminator_trains_every_update_every_th_step_and_the_reward_follows() {
        let (header, body) = rollout();
        let expect = rollout_expect();
        let batches = [RolloutBatch::parse(header, &body, &expect).unwrap()];
        let obs: Vec<f32> = (0..40 * OBS).map(|i| (i as f32 * 0.61).cos()).collect();
        let data = ExpertDataset::new(obs, OBS, vec![10; 4]).unwrap();
        let config = GaifoConfig {
            hidden: vec![8],
            batch_size: 8,
            update_every: 2,
            normalize_reward: true,
            ..GaifoConfig::default()
        };
        let disc = Discriminator::new(&data, config, 3);
        let ppo_config = PpoConfig {
            hidden: vec![8],
            minibatch_size: 8,
            ..PpoConfig::default()
        };
        let ppo = Ppo::new(OBS, PolicyAction::Continuous { act_dim: 1 }, ppo_config, 1);
        let placeholder = RewardModel::Gaifo(disc.reward().clone());
        let mut learner = Learner::new(ppo, Some(disc), placeholder, TerminalValue::Absorb);
        let mut trained = Vec::new();
        for k in 0..3 {
            let stats = learner.step(&batches, k, k as f32 / 3.0);
            trained.push(stats.discriminator.is_some());
            // The actors get the discriminator's reward as it now is, normalisation included.
            let RewardModel::Gaifo(reward) = learner.reward() else {
                panic!("GAIfO's reward model is the discriminator's");
            };
            assert_eq!(reward, learner.discriminator().unwrap().reward());
            assert!(reward.reward_norm().is_some());
        }
        assert_eq!(trained, [true, false, true]);
    }

    #[test]
    fn a_terminal_state_absorbs_at_the_reward_models_own_reward_there() {
        let (header, body) = rollout();
        let expect = rollout_expect();
        let batch = RolloutBatch::parse(header, &body, &expect).unwrap();
        let batches = [batch];
        let mut absorb = learner(TerminalValue::Absorb);
        let mut values = Vec::new();
        absorb.terminal_values_into(&batches, &mut values);
        assert_eq!(values.len(), 8);
        let gamma = absorb.ppo().config.gamma;
        let mut scratch = absorb.reward().scratch(1);
        for (i, &value) in values.iter().enumerate() {
            if ![1, 6].contains(&i) {
                assert_eq!(value, 0.0, "step {i} did not terminate");
                continue;
            }
            let s = &batches[0].final_obs()[i * OBS..(i + 1) * OBS];
            let mut r = [0.0];
            absorb
                .reward()
                .rewards_into(s, s, &[0.0], &mut scratch, &mut r);
            let want = r[0] / (1.0 - gamma);
            assert!(
                (values[i] - want).abs() <= 1e-5 * want.abs().max(1.0),
                "step {i}"
            );
        }
        // Each terminal state its own value: the two differ, as their states do.
        assert_ne!(values[1], values[6]);
        // The ablation: the same value wherever an episode terminated.
        let mut meaning = learner(TerminalValue::Constant(-7.5));
        meaning.terminal_values_into(&batches, &mut values);
        let want: Vec<f32> = (0..8)
            .map(|i| if [1, 6].contains(&i) { -7.5 } else { 0.0 })
            .collect();
        assert_eq!(values, want);
    }
}
