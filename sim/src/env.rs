//! The [`Env`] and [`Expert`] traits every simulator and controller implements.

use crate::error::{ActionError, StateError};
use crate::spec::{EnvSpec, StepInfo};

/// A simulator with a seeded RNG, stepped with actions, writing `f32` observations into the
/// caller's buffer. Physics runs in `f64`.
///
/// Lifecycle: `reset` (optionally reseeding the env's own `ChaCha8Rng`), then `step` until
/// `terminated || truncated`, then `reset` again. Time-limit truncation at
/// `spec().max_episode_steps` is done by the env itself. A `step` after the episode ended
/// keeps simulating (as Gymnasium's unwrapped envs do); [`crate::VecEnv`] resets for you.
///
/// `state_into`/`set_state` cover everything that decides the next step (physics state,
/// step counter, delayed actions, path progress), so a trace can be replayed from any saved
/// state; the RNG (reset draws, sensor noise) is not part of the state, reseed with
/// `reset(Some(seed), ..)` to replay noise.
pub trait Env: Send {
    /// The env's static description.
    fn spec(&self) -> &EnvSpec;

    /// Starts a new episode and writes its first observation into `obs_out`
    /// (`spec().obs_dim()` entries). With `Some(seed)`, the env's RNG is first reseeded with
    /// `ChaCha8Rng::seed_from_u64(seed)`; with `None` it continues its stream.
    ///
    /// # Panics
    /// If `obs_out.len() != spec().obs_dim()` (a programmer error).
    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]);

    /// Advances one control period `spec().dt_s` with `action` and writes the next
    /// observation into `obs_out`. Allocates nothing.
    ///
    /// # Errors
    /// A bad action ([`ActionError`]): wrong length, NaN/inf, discrete index out of range.
    /// The env is left unchanged.
    ///
    /// # Panics
    /// If `obs_out.len() != spec().obs_dim()`.
    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError>;

    /// Writes the current observation into `obs_out` without stepping (noise-free for envs with
    /// sensor noise).
    ///
    /// # Panics
    /// If `obs_out.len() != spec().obs_dim()`.
    fn observe_into(&self, obs_out: &mut [f32]);

    /// Writes the full simulator state (`spec().state_dim()` entries, named by
    /// `spec().state_names`) into `out`.
    ///
    /// # Panics
    /// If `out.len() != spec().state_dim()`.
    fn state_into(&self, out: &mut [f64]);

    /// Restores a state written by [`Env::state_into`].
    ///
    /// # Errors
    /// [`StateError`] for a wrong length or a non-finite / out-of-range entry; the env is left
    /// unchanged.
    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError>;
}

/// A controller that produces demonstrations for an env type `E`.
///
/// Experts may read the full simulator through `env` (for example the car expert reads the
/// front-axle error to the path, the Acrobot expert the angles); `obs` is the observation the
/// env last wrote. The action written into `action_out` (`spec().action_dim()` entries) is
/// always valid for `E`. Experts are deterministic: the same env state gives the same action.
/// The experts of this crate keep no per-episode memory, so one instance can serve every env
/// of a [`crate::VecEnv`] (`expert.act(venv.env(i), obs_row_i, action_row_i)`).
pub trait Expert<E: Env>: Send {
    /// Writes the expert's action for the env's current state into `action_out`.
    ///
    /// # Panics
    /// If `action_out.len() != env.spec().action_dim()`.
    fn act(&mut self, env: &E, obs: &[f32], action_out: &mut [f32]);

    /// Forgets any internal memory at the start of an episode (default: nothing to forget).
    fn reset(&mut self) {}
}

/// Checks a state slice's length, and that every entry is finite.
pub(crate) fn check_state(spec: &EnvSpec, state: &[f64]) -> Result<(), StateError> {
    if state.len() != spec.state_dim() {
        return Err(StateError::Len {
            got: state.len(),
            expected: spec.state_dim(),
        });
    }
    for (name, &value) in spec.state_names.iter().zip(state) {
        if !value.is_finite() {
            return Err(StateError::Value {
                name: name.clone(),
                value,
                expected: "a finite number",
            });
        }
    }
    Ok(())
}

/// [`check_state`] for a state whose last entry is the step counter (Acrobot, quadrotor,
/// standing): also checks that the counter is a non-negative integer, and returns it.
pub(crate) fn check_state_with_steps(spec: &EnvSpec, state: &[f64]) -> Result<usize, StateError> {
    check_state(spec, state)?;
    let steps = state[state.len() - 1];
    if steps < 0.0 || steps.fract() != 0.0 {
        return Err(StateError::Value {
            name: "step".into(),
            value: steps,
            expected: "a non-negative integer",
        });
    }
    Ok(steps as usize)
}

/// Runs one episode of `expert` on `env` from `reset(Some(seed))`, calling `each_step` with
/// the env and the step's result after every step; returns the last step's result.
#[cfg(test)]
pub(crate) fn run_expert_episode<E: Env, X: Expert<E> + ?Sized>(
    env: &mut E,
    expert: &mut X,
    seed: u64,
    mut each_step: impl FnMut(&E, &StepInfo),
) -> StepInfo {
    let mut obs = vec![0.0f32; env.spec().obs_dim()];
    let mut action = vec![0.0f32; env.spec().action_dim()];
    env.reset(Some(seed), &mut obs);
    loop {
        expert.act(env, &obs, &mut action);
        let info = env.step(&action, &mut obs).unwrap();
        each_step(env, &info);
        if info.terminated || info.truncated {
            return info;
        }
    }
}
