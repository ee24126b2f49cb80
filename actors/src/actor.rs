//! [`Actor`]: `E` envs stepped by the current policy for `T` steps, with the reward model
//! applied locally, written straight into a rollout body.

use llpm_nn::{Policy, PolicyScratch};
use llpm_proxy::{RewardModel, RewardScratch};
use llpm_sim::{derive_seed, AnyEnv, ConfigError, EnvConfig, EnvSpec, VecEnv, VecEnvError};
use llpm_transport::{RolloutBatchMut, RolloutHeader, RolloutLayout, EPISODE_RECORD};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::{check_body, ActorsConfigError, MAX_ENVS_PER_ACTOR, MAX_STEPS_PER_ENV};

/// Most values the buffers of one network's pass over a whole batch may hold (2^28 f32,
/// 1 GiB): a weights message cannot make an actor allocate more.
pub const MAX_SCRATCH_VALUES: usize = 1 << 28;

/// Why an actor could not be built or could not step.
#[derive(Debug, thiserror::Error)]
pub enum ActorError {
    /// The `[env]` table is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An env rejected an action or a buffer.
    #[error(transparent)]
    Env(#[from] VecEnvError),
    /// The sizes asked for are out of range (envs, steps, or the rollout body they make).
    #[error(transparent)]
    Sizes(#[from] ActorsConfigError),
    /// The reward model takes observations of another width than the env's.
    #[error("the reward model takes {reward_obs} observations, the env has {env_obs}")]
    RewardShape {
        /// The reward model's observation width.
        reward_obs: usize,
        /// The env's observation width.
        env_obs: usize,
    },
    /// A network's buffers for a whole batch would exceed [`MAX_SCRATCH_VALUES`].
    #[error("the {what}'s buffers for {rows} rows would hold more than 2^28 values (widths {sizes:?}): fewer envs or steps, or a smaller network")]
    TooLarge {
        /// `"policy"` or `"reward model"`.
        what: &'static str,
        /// Rows the buffers are for.
        rows: usize,
        /// The network's widths.
        sizes: Vec<usize>,
    },
    /// The policy does not fit the env.
    #[error("policy maps {policy_obs} observations to {policy_act} action entries, the env has {env_obs} and {env_act}")]
    Shape {
        /// Policy input width.
        policy_obs: usize,
        /// Policy action width.
        policy_act: usize,
        /// Env observation width.
        env_obs: usize,
        /// Env action width.
        env_act: usize,
    },
}

/// One actor: its envs, the policy and reward model of the current weights version, and
/// the per-env state that carries over from one batch to the next.
pub struct Actor {
    id: u32,
    envs: VecEnv<AnyEnv>,
    policy: Policy,
    reward: RewardModel,
    rng: ChaCha8Rng,
    policy_scratch: PolicyScratch,
    reward_scratch: RewardScratch,
    one_reward: RewardScratch,
    obs: Vec<f32>,
    reward_return: Vec<f64>,
    steps: usize,
    batches: u64,
    /// `[env] step_wall_s`: the wait after each vectorised step.
    step_wall: Option<std::time::Duration>,
}

impl Actor {
    /// Builds actor `id` with `envs` copies of the `[env]` env; env `i` and the action
    /// sampler draw from streams derived from `(seed, id)`.
    ///
    /// # Errors
    /// [`ActorError`] for an invalid env config, `envs` or `steps` out of range (as
    /// [`ActorsConfig::validate`](crate::ActorsConfig::validate) bounds them, checked before
    /// anything is allocated) or a rollout body beyond the transport's limit, a policy or
    /// reward model that does not fit the env, or networks whose buffers would be too large.
    pub fn new(
        id: u32,
        env: &EnvConfig,
        envs: usize,
        steps: usize,
        seed: u64,
        policy: Policy,
        reward: RewardModel,
    ) -> Result<Self, ActorError> {
        let bounds = [
            (
                "envs_per_actor",
                envs,
                MAX_ENVS_PER_ACTOR,
                "expected 1 to 4096",
            ),
            (
                "steps_per_env",
                steps,
                MAX_STEPS_PER_ENV,
                "expected 1 to 1000000",
            ),
        ];
        for (field, value, max, expected) in bounds {
            if !(1..=max).contains(&value) {
                let value = value.to_string();
                return Err(ActorsConfigError {
                    field,
                    value,
                    expected,
                }
                .into());
            }
        }
        let actor_seed = derive_seed(seed, u64::from(id), 0);
        let mut vec_env = VecEnv::from_config(env, envs, actor_seed)?;
        let spec = vec_env.spec().clone();
        check_body(steps, envs, spec.obs_dim(), spec.action_dim())?;
        check_models(&spec, &policy, &reward, envs, steps)?;
        let mut obs = vec![0.0; envs * spec.obs_dim()];
        vec_env.reset(&mut obs)?;
        Ok(Self {
            id,
            rng: ChaCha8Rng::seed_from_u64(derive_seed(
                actor_seed,
                llpm_sim::streams::ACTION_STREAM,
                0,
            )),
            policy_scratch: policy.scratch(envs),
            reward_scratch: reward.scratch(steps * envs),
            one_reward: reward.scratch(1),
            envs: vec_env,
            policy,
            reward,
            obs,
            reward_return: vec![0.0; envs],
            steps,
            batches: 0,
            step_wall: (env.step_wall_s > 0.0)
                .then(|| std::time::Duration::from_secs_f64(env.step_wall_s)),
        })
    }

    /// The env's spec.
    pub fn spec(&self) -> &EnvSpec {
        self.envs.spec()
    }

    /// The shape of this actor's rollout bodies.
    pub fn layout(&self) -> RolloutLayout {
        let spec = self.envs.spec();
        RolloutLayout {
            steps: self.steps,
            envs: self.envs.num_envs(),
            obs_dim: spec.obs_dim(),
            act_dim: spec.action_dim(),
        }
    }

    /// Replaces the policy and the reward model (a new weights version); buffers are made
    /// anew only when a network's widths change.
    ///
    /// # Errors
    /// [`ActorError::Shape`] if the policy does not fit the env,
    /// [`ActorError::RewardShape`] if the reward model does not, [`ActorError::TooLarge`]
    /// if a network's buffers would be too large; the actor is left as it was.
    pub fn set_weights(&mut self, policy: Policy, reward: RewardModel) -> Result<(), ActorError> {
        let envs = self.envs.num_envs();
        check_models(self.envs.spec(), &policy, &reward, envs, self.steps)?;
        if policy.net.sizes() != self.policy.net.sizes() {
            self.policy_scratch = policy.scratch(envs);
        }
        let same_kind = std::mem::discriminant(&reward) == std::mem::discriminant(&self.reward);
        if !same_kind || reward.network_sizes() != self.reward.network_sizes() {
            self.reward_scratch = reward.scratch(self.steps * envs);
            self.one_reward = reward.scratch(1);
        }
        self.policy = policy;
        self.reward = reward;
        Ok(())
    }

    /// Collects one batch of `T` steps on every env with the current policy, writing it
    /// into `body` (`layout().body_len()` values) and filling `header`'s counts.
    ///
    /// Episodes carry over between batches: the env state, the step counters and the
    /// running returns continue where the previous batch stopped.
    ///
    /// # Errors
    /// [`ActorError::Env`] if an env rejects a buffer (a programmer error upstream).
    ///
    /// # Panics
    /// If `body` does not have `layout().body_len()` values.
    pub fn collect(
        &mut self,
        run_id: u64,
        policy_version: u64,
        body: &mut [f32],
    ) -> Result<RolloutHeader, ActorError> {
        let layout = self.layout();
        let (t_max, e, d, w) = (layout.steps, layout.envs, layout.obs_dim, layout.act_dim);
        let out = RolloutBatchMut::new(body, &layout);
        out.final_obs.fill(0.0);
        out.obs[..e * d].copy_from_slice(&self.obs);
        self.envs.clear_finished();
        for t in 0..t_max {
            let (before, after) = out.obs.split_at_mut((t + 1) * e * d);
            let obs_t = &before[t * e * d..];
            let act_t = &mut out.act[t * e * w..(t + 1) * e * w];
            let logp_t = &mut out.logp[t * e..(t + 1) * e];
            self.policy.act_into(
                obs_t,
                &mut self.policy_scratch,
                Some(&mut self.rng),
                act_t,
                logp_t,
            );
            let rows = t * e..(t + 1) * e;
            self.envs.step(
                act_t,
                llpm_sim::VecStepOut {
                    obs: &mut after[..e * d],
                    task_reward: &mut out.task_reward[rows.clone()],
                    terminated: &mut out.terminated[rows.clone()],
                    truncated: &mut out.truncated[rows.clone()],
                    final_obs: &mut out.final_obs[t * e * d..(t + 1) * e * d],
                },
            )?;
            if let Some(wait) = self.step_wall {
                std::thread::sleep(wait);
            }
        }
        // Rewards of all T·E transitions at once: obs[0..T] → obs[1..T+1] ...
        let te = t_max * e;
        self.reward.rewards_into(
            &out.obs[..te * d],
            &out.obs[e * d..],
            out.task_reward,
            &mut self.reward_scratch,
            out.reward,
        );
        // ... then the transitions that ended an episode, whose s' is the final observation.
        for i in 0..te {
            if out.terminated[i] != 0.0 || out.truncated[i] != 0.0 {
                self.reward.rewards_into(
                    &out.obs[i * d..(i + 1) * d],
                    &out.final_obs[i * d..(i + 1) * d],
                    &out.task_reward[i..i + 1],
                    &mut self.one_reward,
                    &mut out.reward[i..i + 1],
                );
            }
        }
        // Finished episodes, in the order they ended.
        let mut count = 0;
        let mut finished = self.envs.finished().iter();
        for t in 0..t_max {
            for env in 0..e {
                let i = t * e + env;
                self.reward_return[env] += f64::from(out.reward[i]);
                if out.terminated[i] != 0.0 || out.truncated[i] != 0.0 {
                    let stats = finished.next().expect("one record per ended episode");
                    debug_assert_eq!(stats.env, env);
                    let rec = &mut out.episodes[count * EPISODE_RECORD..][..EPISODE_RECORD];
                    rec[0] = stats.task_return as f32;
                    rec[1] = stats.length as f32;
                    rec[2] = self.reward_return[env] as f32;
                    self.reward_return[env] = 0.0;
                    count += 1;
                }
            }
        }
        self.obs.copy_from_slice(&out.obs[te * d..]);
        let mut header = RolloutHeader::new(run_id, self.id, policy_version, layout);
        header.batch_seq = self.batches;
        header.episode_count = count as u32;
        self.batches += 1;
        Ok(header)
    }
}

impl std::fmt::Debug for Actor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Actor")
            .field("id", &self.id)
            .field("env", &self.envs.spec().name)
            .field("envs", &self.envs.num_envs())
            .field("steps", &self.steps)
            .field("batches", &self.batches)
            .finish()
    }
}

/// Checks that `policy` and `reward` fit the env of `spec`, and that their buffers for
/// `envs` (policy) and `envs × steps` (reward) rows stay within [`MAX_SCRATCH_VALUES`].
fn check_models(
    spec: &EnvSpec,
    policy: &Policy,
    reward: &RewardModel,
    envs: usize,
    steps: usize,
) -> Result<(), ActorError> {
    check_shape(spec, policy)?;
    if let Some(reward_obs) = reward.obs_dim() {
        if reward_obs != spec.obs_dim() {
            return Err(ActorError::RewardShape {
                reward_obs,
                env_obs: spec.obs_dim(),
            });
        }
    }
    let rows = envs * steps; // both bounded: at most 2^12 · 10^6
    let nets = [
        ("policy", Some(policy.net.sizes()), envs),
        ("reward model", reward.network_sizes(), rows),
    ];
    for (what, sizes, rows) in nets {
        let Some(sizes) = sizes else { continue };
        // Each layer's output, two gradient buffers of the widest, and the inputs: at most
        // three values per width and row.
        let values = sizes
            .iter()
            .try_fold(0usize, |n, &w| n.checked_add(w))
            .and_then(|n| n.checked_mul(3))
            .and_then(|n| n.checked_mul(rows));
        if values.is_none_or(|n| n > MAX_SCRATCH_VALUES) {
            let sizes = sizes.to_vec();
            return Err(ActorError::TooLarge { what, rows, sizes });
        }
    }
    Ok(())
}

fn check_shape(spec: &EnvSpec, policy: &Policy) -> Result<(), ActorError> {
    if policy.obs_dim() != spec.obs_dim() || policy.action.wire_dim() != spec.action_dim() {
        return Err(ActorError::Shape {
            policy_obs: policy.obs_dim(),
            policy_act: policy.action.wire_dim(),
            env_obs: spec.obs_dim(),
            env_act: spec.action_dim(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use llpm_nn::{Activation, PolicyAction};
    use llpm_transport::{RolloutBatch, RolloutExpect};

    fn actor(seed: u64) -> Actor {
        let env = EnvConfig::named("acrobot").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let policy = Policy::new(
            6,
            PolicyAction::Discrete { n: 3 },
            &[16],
            Activation::Tanh,
            &mut rng,
        );
        Actor::new(1, &env, 3, 300, seed, policy, RewardModel::Task).unwrap()
    }

    #[test]
    fn a_batch_validates_and_its_rewards_and_episodes_add_up() {
        let mut a = actor(4);
        let layout = a.layout();
        let mut body = vec![0.0; layout.body_len()];
        let mut episodes = 0usize;
        for version in 0..3 {
            let header = a.collect(7, version, &mut body).unwrap();
            let batch = RolloutBatch::parse(
                header,
                &body,
                &RolloutExpect {
                    run_id: 7,
                    obs_dim: 6,
                    act_dim: 1,
                    steps: layout.steps,
                    envs: layout.envs,
                    discrete_actions: Some(3),
                    max_episode_steps: 500,
                },
            )
            .unwrap();
            assert_eq!(batch.header().batch_seq, version);
            // Task reward: the optimised reward equals it.
            assert_eq!(batch.reward(), batch.task_reward());
            for rec in batch.episodes().chunks_exact(EPISODE_RECORD) {
                assert!(rec[1] >= 1.0 && rec[1] <= 500.0);
                assert!(
                    (rec[0] - rec[2]).abs() < 1e-3,
                    "task and reward returns agree"
                );
            }
            let ended = batch
                .terminated()
                .iter()
                .zip(batch.truncated())
                .filter(|(a, b)| **a != 0.0 || **b != 0.0)
                .count();
            assert_eq!(ended, batch.header().episode_count as usize);
            episodes += ended;
        }
        // Acrobot truncates at 500 steps: 900 steps on each of 3 envs end at least 3 episodes.
        assert!(episodes >= 3, "{episodes}");
    }

    #[test]
    fn same_seed_gives_the_same_batch_and_another_seed_differs() {
        let collect = |seed| {
            let mut a = actor(seed);
            let mut body = vec![0.0; a.layout().body_len()];
            a.collect(1, 0, &mut body).unwrap();
            body
        };
        let (a, b, c) = (collect(9), collect(9), collect(10));
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    /// A quadratic proxy reward on the car: its reward depends on `s'`, so that the transition
    /// into a terminal state gives another reward than one into the next episode's reset.
    fn car_actor_with_proxy() -> Actor {
        use llpm_proxy::{ProxyModel, ProxyReward, RewardShape, RewardTransform};
        let env = EnvConfig::named("car").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(0);
        let action = PolicyAction::Continuous { act_dim: 2 };
        let policy = Policy::new(4, action, &[8], Activation::Tanh, &mut rng);
        let model = ProxyModel::quadratic(vec![0.0, 0.0, 0.0, 1.0], vec![1.0; 4], 1.0);
        let transform = RewardTransform {
            shape: RewardShape::Log,
            k: 1.0,
            epsilon: 1e-3,
            beta2: 1.0,
            v_clip: 100.0,
            dt_s: 0.1,
        };
        let reward = RewardModel::Proxy(ProxyReward { model, transform });
        Actor::new(1, &env, 4, 200, 3, policy, reward).unwrap()
    }

    #[test]
    fn an_ended_episode_is_rewarded_for_the_step_into_its_final_state() {
        let mut a = car_actor_with_proxy();
        let reward = a.reward.clone();
        let layout = a.layout();
        let (e, d) = (layout.envs, layout.obs_dim);
        let mut body = vec![0.0; layout.body_len()];
        let header = a.collect(7, 0, &mut body).unwrap();
        let batch = RolloutBatch::parse(
            header,
            &body,
            &RolloutExpect {
                run_id: 7,
                obs_dim: d,
                act_dim: 2,
                steps: layout.steps,
                envs: e,
                discrete_actions: None,
                max_episode_steps: 10_000,
            },
        )
        .unwrap();
        let mut scratch = reward.scratch(1);
        let (mut ended, mut differ) = (0, 0);
        for i in 0..layout.steps * e {
            if batch.terminated()[i] == 0.0 && batch.truncated()[i] == 0.0 {
                continue;
            }
            ended += 1;
            let s = &batch.obs()[i * d..(i + 1) * d];
            let final_obs = &batch.final_obs()[i * d..(i + 1) * d];
            let reset_obs = &batch.obs()[(i + e) * d..(i + e + 1) * d];
            let task = &batch.task_reward()[i..i + 1];
            let (mut to_final, mut to_reset) = ([0f32], [0f32]);
            reward.rewards_into(s, final_obs, task, &mut scratch, &mut to_final);
            reward.rewards_into(s, reset_obs, task, &mut scratch, &mut to_reset);
            assert_eq!(
                batch.reward()[i].to_bits(),
                to_final[0].to_bits(),
                "step {i}"
            );
            differ += usize::from(to_final[0] != to_reset[0]);
        }
        // A random policy leaves the car's track within a few dozen steps; the step into the
        // final state is rewarded otherwise than one into the reset would be.
        assert!(
            ended >= 4 && differ >= 1,
            "{ended} episodes ended, {differ} rewards differ"
        );
    }
}
