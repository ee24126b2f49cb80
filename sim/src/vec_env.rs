//! [`VecEnv`]: `E` copies of one env stepped together into caller-provided flat buffers.

use rayon::prelude::*;

use crate::env::Env;
use crate::error::{ActionError, VecEnvError};
use crate::rng::{derive_seed, ENV_STREAM};
use crate::spec::EnvSpec;

/// Statistics of one finished episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeStats {
    /// Index of the env in the [`VecEnv`].
    pub env: usize,
    /// Sum of task rewards over the episode (summed in `f64`).
    pub task_return: f64,
    /// Number of steps of the episode.
    pub length: usize,
    /// The episode ended by termination (`true`) or truncation (`false`).
    pub terminated: bool,
}

/// Output buffers of [`VecEnv::step`], flat row-major `f32` (`E` rows), as in the
/// `RolloutBatch` wire format: `obs[E][obs_dim]`, `task_reward[E]`, `terminated[E]`,
/// `truncated[E]` (flags as `0.0`/`1.0`) and `final_obs[E][obs_dim]`.
#[derive(Debug)]
pub struct VecStepOut<'a> {
    /// Next observation per env; for an env whose episode just ended, the first observation
    /// of its new episode (auto-reset).
    pub obs: &'a mut [f32],
    /// Task reward of the transition.
    pub task_reward: &'a mut [f32],
    /// `1.0` if the episode terminated at this step.
    pub terminated: &'a mut [f32],
    /// `1.0` if the episode was truncated at this step.
    pub truncated: &'a mut [f32],
    /// For envs whose episode ended at this step (`terminated` or `truncated` is 1): the
    /// observation before the reset, i.e. the episode's last observation. Rows of other envs
    /// are left untouched.
    pub final_obs: &'a mut [f32],
}

struct Slot<E> {
    env: E,
    task_return: f64,
    length: usize,
    ended: Option<EpisodeStats>,
}

/// `E` copies of an env, stepped together, auto-reset when an episode ends.
///
/// Env `i` is seeded at [`VecEnv::reset`] with `derive_seed(seed, ENV_STREAM, i)` and then
/// keeps its own RNG stream, so results are bit-identical with or without rayon and for any
/// thread count. Steps allocate nothing (the finished-episode list has room for `4 E` entries
/// and only grows if the caller never clears it).
///
/// # Examples
/// ```
/// use llpm_sim::{Acrobot, VecEnv, VecStepOut};
/// let e = 4;
/// let mut venv = VecEnv::new((0..e).map(|_| Acrobot::new()).collect(), 42);
/// let d = venv.spec().obs_dim();
/// let (mut obs, mut fin) = (vec![0.0f32; e * d], vec![0.0f32; e * d]);
/// let (mut rew, mut term, mut trunc) = (vec![0.0f32; e], vec![0.0f32; e], vec![0.0f32; e]);
/// venv.reset(&mut obs)?;
/// let actions = vec![2.0f32; e]; // discrete: the index as f32
/// for _ in 0..10 {
///     venv.step(&actions, VecStepOut { obs: &mut obs, task_reward: &mut rew,
///         terminated: &mut term, truncated: &mut trunc, final_obs: &mut fin })?;
/// }
/// assert_eq!(rew, vec![-1.0; e]);
/// # Ok::<(), Box<dyn std::error::Error>>(())
/// ```
pub struct VecEnv<E: Env> {
    slots: Vec<Slot<E>>,
    seed: u64,
    parallel: bool,
    finished: Vec<EpisodeStats>,
    obs_dim: usize,
    action_dim: usize,
}

impl<E: Env> VecEnv<E> {
    /// Wraps `envs` (all built from the same config). Sequential stepping by default; see
    /// [`VecEnv::set_parallel`]. Call [`VecEnv::reset`] before the first step.
    ///
    /// # Panics
    /// If `envs` is empty or the envs' observation/action dims differ.
    pub fn new(envs: Vec<E>, seed: u64) -> Self {
        assert!(!envs.is_empty(), "VecEnv needs at least one env");
        let obs_dim = envs[0].spec().obs_dim();
        let action_dim = envs[0].spec().action_dim();
        assert!(
            envs.iter()
                .all(|e| e.spec().obs_dim() == obs_dim && e.spec().action_dim() == action_dim),
            "VecEnv envs must share one spec"
        );
        let n = envs.len();
        let slots = envs
            .into_iter()
            .map(|env| Slot {
                env,
                task_return: 0.0,
                length: 0,
                ended: None,
            })
            .collect();
        Self {
            slots,
            seed,
            parallel: false,
            finished: Vec::with_capacity(4 * n),
            obs_dim,
            action_dim,
        }
    }

    /// Steps envs in parallel with rayon (`true`) or one after the other (`false`). Results are
    /// identical either way. The envs themselves never allocate; rayon's job queue does when
    /// `step` is called from outside a rayon pool (about one 1.5 KB block per 63 calls), so call
    /// from inside `ThreadPool::install` for a strictly allocation-free loop.
    pub fn set_parallel(&mut self, parallel: bool) {
        self.parallel = parallel;
    }

    /// Sets the seed the next [`VecEnv::reset`] derives the env seeds from.
    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }

    /// Number of envs `E`.
    pub fn num_envs(&self) -> usize {
        self.slots.len()
    }

    /// The spec of env 0 (all envs share it).
    pub fn spec(&self) -> &EnvSpec {
        self.slots[0].env.spec()
    }

    /// Env `i`, e.g. for an [`crate::Expert`] that reads the simulator state.
    ///
    /// # Panics
    /// If `i >= num_envs()`.
    pub fn env(&self, i: usize) -> &E {
        &self.slots[i].env
    }

    /// Env `i`, mutable (e.g. to `set_state` before replaying).
    ///
    /// # Panics
    /// If `i >= num_envs()`.
    pub fn env_mut(&mut self, i: usize) -> &mut E {
        &mut self.slots[i].env
    }

    /// Reseeds env `i` with `derive_seed(seed, ENV_STREAM, i)`, resets all envs and writes their
    /// first observations into `obs` (`[E][obs_dim]`). Clears the finished-episode list.
    ///
    /// # Errors
    /// [`VecEnvError::BufferLen`] if `obs` is not `E × obs_dim` long.
    pub fn reset(&mut self, obs: &mut [f32]) -> Result<(), VecEnvError> {
        check_len("obs", obs.len(), self.slots.len() * self.obs_dim)?;
        let seed = self.seed;
        for (i, (slot, o)) in self
            .slots
            .iter_mut()
            .zip(obs.chunks_mut(self.obs_dim))
            .enumerate()
        {
            slot.env
                .reset(Some(derive_seed(seed, ENV_STREAM, i as u64)), o);
            slot.task_return = 0.0;
            slot.length = 0;
            slot.ended = None;
        }
        self.finished.clear();
        Ok(())
    }

    /// Steps every env with its row of `actions` (`[E][action_dim]`), writing into `out`; an env
    /// whose episode ends is reset at once (its final observation goes to `out.final_obs`) and
    /// its [`EpisodeStats`] are appended to [`VecEnv::finished`] in env order.
    ///
    /// # Errors
    /// [`VecEnvError::BufferLen`] for a buffer of the wrong size, [`VecEnvError::Action`] (with
    /// the env index) for a bad action. All actions are checked before any env steps, so on
    /// error no env has moved.
    pub fn step(&mut self, actions: &[f32], out: VecStepOut<'_>) -> Result<(), VecEnvError> {
        let (n, od, ad) = (self.slots.len(), self.obs_dim, self.action_dim);
        check_len("actions", actions.len(), n * ad)?;
        check_len("obs", out.obs.len(), n * od)?;
        check_len("task_reward", out.task_reward.len(), n)?;
        check_len("terminated", out.terminated.len(), n)?;
        check_len("truncated", out.truncated.len(), n)?;
        check_len("final_obs", out.final_obs.len(), n * od)?;
        for (i, (slot, a)) in self.slots.iter().zip(actions.chunks(ad)).enumerate() {
            slot.env
                .spec()
                .action_space
                .check(a)
                .map_err(|e| ActionError::InEnv {
                    env: i,
                    source: Box::new(e),
                })?;
        }
        let VecStepOut {
            obs,
            task_reward,
            terminated,
            truncated,
            final_obs,
        } = out;
        if self.parallel {
            self.slots
                .par_iter_mut()
                .with_min_len(4)
                .zip(actions.par_chunks(ad))
                .zip(obs.par_chunks_mut(od))
                .zip(task_reward.par_iter_mut())
                .zip(terminated.par_iter_mut())
                .zip(truncated.par_iter_mut())
                .zip(final_obs.par_chunks_mut(od))
                .enumerate()
                .try_for_each(|(i, ((((((s, a), o), r), te), tr), f))| {
                    step_slot(i, s, a, o, r, te, tr, f)
                })?;
        } else {
            for (i, ((((((s, a), o), r), te), tr), f)) in self
                .slots
                .iter_mut()
                .zip(actions.chunks(ad))
                .zip(obs.chunks_mut(od))
                .zip(task_reward.iter_mut())
                .zip(terminated.iter_mut())
                .zip(truncated.iter_mut())
                .zip(final_obs.chunks_mut(od))
                .enumerate()
            {
                step_slot(i, s, a, o, r, te, tr, f)?;
            }
        }
        for slot in &mut self.slots {
            if let Some(stats) = slot.ended.take() {
                self.finished.push(stats);
            }
        }
        Ok(())
    }

    /// Episodes finished since the last [`VecEnv::reset`] or [`VecEnv::clear_finished`], in
    /// order of finishing (env order within one step).
    pub fn finished(&self) -> &[EpisodeStats] {
        &self.finished
    }

    /// Empties the finished-episode list (keeps its capacity).
    pub fn clear_finished(&mut self) {
        self.finished.clear();
    }
}

#[allow(clippy::too_many_arguments)]
fn step_slot<E: Env>(
    index: usize,
    slot: &mut Slot<E>,
    action: &[f32],
    obs: &mut [f32],
    reward: &mut f32,
    terminated: &mut f32,
    truncated: &mut f32,
    final_obs: &mut [f32],
) -> Result<(), ActionError> {
    let info = slot.env.step(action, obs).map_err(|e| ActionError::InEnv {
        env: index,
        source: Box::new(e),
    })?;
    *reward = info.task_reward;
    *terminated = f32::from(u8::from(info.terminated));
    *truncated = f32::from(u8::from(info.truncated));
    slot.task_return += f64::from(info.task_reward);
    slot.length += 1;
    if info.terminated || info.truncated {
        final_obs.copy_from_slice(obs);
        slot.ended = Some(EpisodeStats {
            env: index,
            task_return: slot.task_return,
            length: slot.length,
            terminated: info.terminated,
        });
        slot.task_return = 0.0;
        slot.length = 0;
        slot.env.reset(None, obs);
    }
    Ok(())
}

fn check_len(buffer: &'static str, got: usize, expected: usize) -> Result<(), VecEnvError> {
    if got == expected {
        Ok(())
    } else {
        Err(VecEnvError::BufferLen {
            buffer,
            got,
            expected,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Acrobot, Car, CarConfig, CarParamSet, PathName};

    struct Bufs {
        obs: Vec<f32>,
        r: Vec<f32>,
        te: Vec<f32>,
        tr: Vec<f32>,
        fin: Vec<f32>,
    }

    impl Bufs {
        fn new(e: usize, d: usize) -> Self {
            Self {
                obs: vec![0.0; e * d],
                r: vec![0.0; e],
                te: vec![0.0; e],
                tr: vec![0.0; e],
                fin: vec![f32::NAN; e * d],
            }
        }
        fn out(&mut self) -> VecStepOut<'_> {
            VecStepOut {
                obs: &mut self.obs,
                task_reward: &mut self.r,
                terminated: &mut self.te,
                truncated: &mut self.tr,
                final_obs: &mut self.fin,
            }
        }
    }

    #[test]
    fn ended_episode_is_reset_and_its_last_obs_kept_in_final_obs() {
        // Hardware car on path I with full steering leaves the track within a few steps.
        let config = CarConfig {
            params: CarParamSet::Hardware,
            path: PathName::PathI,
            ..CarConfig::default()
        };
        let mut venv = VecEnv::new(vec![Car::from_config(&config).unwrap(); 2], 4);
        let mut b = Bufs::new(2, 4);
        venv.reset(&mut b.obs).unwrap();
        let actions = [1.0, 1.0, 0.0, 0.0]; // env 0 steers off, env 1 drives straight
        let mut steps = 0;
        while b.te[0] == 0.0 {
            venv.step(&actions, b.out()).unwrap();
            steps += 1;
            assert!(steps < 50);
        }
        // Final obs: beyond the track; new obs: a fresh start near the path.
        assert!(b.fin[2].abs() > config_half_width(), "{:?}", &b.fin[..4]);
        assert!(b.obs[2].abs() <= 0.05 + 1e-6, "{:?}", &b.obs[..4]);
        assert!(
            b.fin[4..].iter().all(|x| x.is_nan()),
            "rows of running envs are untouched"
        );
        let stats = venv.finished();
        assert_eq!(stats.len(), 1);
        assert_eq!(
            (stats[0].env, stats[0].length, stats[0].terminated),
            (0, steps, true)
        );
        // Leaving the track charges the rest of the time limit (about one per step).
        let limit = venv.env(0).spec().max_episode_steps;
        assert!(stats[0].task_return < -((limit - steps) as f64) + 2.0 * steps as f64);
        assert_eq!(venv.env(0).steps_taken(), 0);
    }

    fn config_half_width() -> f32 {
        crate::car::CarParams::hardware().track_half_width_m as f32
    }

    #[test]
    fn acrobot_truncates_at_500_steps_with_stats() {
        let mut venv = VecEnv::new(vec![Acrobot::new()], 0);
        let mut b = Bufs::new(1, 6);
        venv.reset(&mut b.obs).unwrap();
        for t in 1..=500 {
            venv.step(&[1.0], b.out()).unwrap();
            if b.te[0] == 1.0 {
                panic!("no torque should not reach the goal");
            }
            assert_eq!(b.tr[0] == 1.0, t == 500);
        }
        assert_eq!(venv.finished()[0].length, 500);
        assert_eq!(venv.finished()[0].task_return, -500.0);
    }

    #[test]
    fn bad_buffers_and_actions_are_errors_naming_them_and_nothing_moves() {
        let mut venv = VecEnv::new(vec![Acrobot::new(); 3], 0);
        let mut b = Bufs::new(3, 6);
        venv.reset(&mut b.obs).unwrap();
        let before = b.obs.clone();
        let err = venv.step(&[0.0, 1.0], b.out()).unwrap_err();
        assert!(matches!(
            err,
            VecEnvError::BufferLen {
                buffer: "actions",
                got: 2,
                expected: 3
            }
        ));
        let err = venv.step(&[0.0, 1.0, 7.0], b.out()).unwrap_err();
        assert!(err.to_string().contains("env 2"), "{err}");
        let mut short = vec![0.0; 5];
        let err = venv
            .step(
                &[0.0; 3],
                VecStepOut {
                    obs: &mut b.obs,
                    task_reward: &mut short,
                    terminated: &mut b.te,
                    truncated: &mut b.tr,
                    final_obs: &mut b.fin,
                },
            )
            .unwrap_err();
        assert!(matches!(
            err,
            VecEnvError::BufferLen {
                buffer: "task_reward",
                ..
            }
        ));
        assert_eq!(b.obs, before);
        assert!((0..3).all(|i| venv.env(i).steps() == 0));
        assert!(venv.reset(&mut [0.0; 4]).is_err());
    }
}
