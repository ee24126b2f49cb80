//! The `[actors]` table.

pub use llpm_transport::schedule::Take;
use llpm_transport::RolloutLayout;
use serde::{Deserialize, Serialize};

/// Most actors (batches per iteration) and local actors a table may ask for.
pub const MAX_ACTORS: usize = 4096;

/// Most envs one actor may step together (`envs_per_actor`).
pub const MAX_ENVS_PER_ACTOR: usize = 4096;

/// Most steps per env in one rollout batch (`steps_per_env`).
pub const MAX_STEPS_PER_ENV: usize = 1_000_000;

/// Most policy versions a batch may lag (`max_lag`).
pub const MAX_LAG: u64 = 1000;

/// Largest rollout body, in bytes: the transport's limit (256 MiB of f32, 2^26 values).
pub const MAX_ROLLOUT_BODY_BYTES: usize = llpm_transport::rollout::limits::MAX_BODY_BYTES;

/// How experience is collected: the `[actors]` table. One iteration collects
/// `actors × envs_per_actor × steps_per_env` env steps.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActorsConfig {
    /// Rollout batches per PPO iteration, one per actor; 0 means one per core.
    pub actors: usize,
    /// `E`: envs each actor steps together.
    pub envs_per_actor: usize,
    /// `T`: steps per env in one rollout batch.
    pub steps_per_env: usize,
    /// Run the actors as `llpm actor` processes over iceoryx2 (true) or as threads of the
    /// learner (false; same results, no transport).
    pub processes: bool,
    /// Local actor processes to spawn; 0 means `actors`. Fewer than `actors` leaves batches
    /// for remote actors (over Zenoh) to contribute.
    pub local: usize,
    /// Accept batches up to this many policy versions old (0: synchronous PPO; 2 by default
    /// when remote actors may join, a `[transport.zenoh]` table, unless set). Actors then
    /// collect one batch ahead, during the update, which the next iteration trains on (with
    /// `take = "all"`, `max_lag + 1` per version); PPO's ratio uses the behaviour
    /// log-probabilities carried in the batch.
    pub max_lag: u64,
    /// What a local actor slot that keeps dying (6 times in a row without delivering a batch;
    /// it is restarted with a growing back-off until then) does to the run: `"retire"` (default) stops restarting
    /// it and the living actors make up its batches — the run fails only when every slot
    /// is retired; `"fail"` ends the run at once.
    pub on_failure: OnActorFailure,
    /// Which batches an iteration trains on: `"fixed"` (default; `"all"` when remote actors
    /// may join, a `[transport.zenoh]` table, unless set) the first `actors` batches to arrive; `"all"` every batch the fleet delivers for it, so that the PPO batch grows
    /// with the fleet (at most 8 × `actors` batches, and 64 at least). An iteration then
    /// waits, up to `elastic_wait_s` after its first `actors` batches, for every live actor
    /// (one that delivered within the last 2 versions); with `max_lag > 0` it also takes
    /// every batch waiting within the lag window.
    pub take: Take,
    /// With `take = "all"`: the longest wait (s) for the live actors once `actors` batches
    /// are in.
    pub elastic_wait_s: f64,
}

/// `[actors] on_failure`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OnActorFailure {
    /// Stop restarting the slot; the run goes on with the others.
    #[default]
    Retire,
    /// End the run with an error naming the slot.
    Fail,
}

impl Default for ActorsConfig {
    fn default() -> Self {
        Self {
            actors: 2,
            envs_per_actor: 4,
            steps_per_env: 256,
            processes: true,
            local: 0,
            max_lag: 0,
            on_failure: OnActorFailure::Retire,
            take: Take::Fixed,
            elastic_wait_s: 0.5,
        }
    }
}

/// An `[actors]` value out of range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[actors] {field} = {value}: {expected}")]
pub struct ActorsConfigError {
    /// The key.
    pub field: &'static str,
    /// Its value.
    pub value: String,
    /// What is expected.
    pub expected: &'static str,
}

impl ActorsConfig {
    /// Actor batches per iteration: `actors`, or one per core for 0.
    pub fn batches_per_iteration(&self) -> usize {
        match self.actors {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        }
    }

    /// Local actors (processes or threads) to start: `local`, or every batch's actor for 0.
    pub fn local_actors(&self) -> usize {
        match self.local {
            0 => self.batches_per_iteration(),
            n => n,
        }
    }

    /// Env steps one iteration collects.
    pub fn steps_per_iteration(&self) -> usize {
        self.batches_per_iteration() * self.envs_per_actor * self.steps_per_env
    }

    /// Checks the table: `actors` and `local` at most [`MAX_ACTORS`], `envs_per_actor` 1 to
    /// [`MAX_ENVS_PER_ACTOR`], `steps_per_env` 1 to [`MAX_STEPS_PER_ENV`], `max_lag` at
    /// most [`MAX_LAG`], and a rollout body of at most [`MAX_ROLLOUT_BODY_BYTES`] even for
    /// one observation and one action entry ([`ActorsConfig::check_body`] checks the env's
    /// real widths). An actor builds itself from a run config that may come from the
    /// network: a table that passes cannot ask it for an absurd allocation.
    ///
    /// # Errors
    /// An [`ActorsConfigError`] naming the first key out of range.
    pub fn validate(&self) -> Result<(), ActorsConfigError> {
        let err = |field, value: String, expected| ActorsConfigError {
            field,
            value,
            expected,
        };
        let sizes = [
            (
                "actors",
                self.actors,
                0,
                MAX_ACTORS,
                "expected at most 4096 (0: one per core)",
            ),
            (
                "local",
                self.local,
                0,
                MAX_ACTORS,
                "expected at most 4096 (0: `actors`)",
            ),
            (
                "envs_per_actor",
                self.envs_per_actor,
                1,
                MAX_ENVS_PER_ACTOR,
                "expected 1 to 4096",
            ),
            (
                "steps_per_env",
                self.steps_per_env,
                1,
                MAX_STEPS_PER_ENV,
                "expected 1 to 1000000",
            ),
        ];
        for (field, value, min, max, expected) in sizes {
            if !(min..=max).contains(&value) {
                let expected = if value == 0 {
                    "expected at least 1"
                } else {
                    expected
                };
                return Err(err(field, value.to_string(), expected));
            }
        }
        if self.max_lag > MAX_LAG {
            return Err(err(
                "max_lag",
                self.max_lag.to_string(),
                "expected at most 1000",
            ));
        }
        if !(self.elastic_wait_s.is_finite() && (0.0..=60.0).contains(&self.elastic_wait_s)) {
            return Err(err(
                "elastic_wait_s",
                self.elastic_wait_s.to_string(),
                "expected seconds from 0 to 60",
            ));
        }
        self.check_body(1, 1)
    }

    /// Checks that a rollout body of this table's `steps_per_env` × `envs_per_actor` for an
    /// env of `obs_dim` observations and `act_dim` action entries fits the transport: at
    /// most [`MAX_ROLLOUT_BODY_BYTES`], computed with checked arithmetic.
    ///
    /// # Errors
    /// An [`ActorsConfigError`] about `steps_per_env` with the body's size.
    pub fn check_body(&self, obs_dim: usize, act_dim: usize) -> Result<(), ActorsConfigError> {
        check_body(self.steps_per_env, self.envs_per_actor, obs_dim, act_dim)
    }
}

/// [`ActorsConfig::check_body`] for `steps` × `envs`: the transport's own check of a
/// layout ([`RolloutLayout::check`]), so that a batch an actor may make is one a learner
/// accepts.
pub(crate) fn check_body(
    steps: usize,
    envs: usize,
    obs_dim: usize,
    act_dim: usize,
) -> Result<(), ActorsConfigError> {
    let layout = RolloutLayout {
        steps,
        envs,
        obs_dim,
        act_dim,
    };
    layout.check().map(|_| ()).map_err(|e| ActorsConfigError {
        field: "steps_per_env",
        value: format!(
            "{steps} (× envs_per_actor = {envs}, obs_dim {obs_dim}, act_dim {act_dim}): {e}"
        ),
        expected: "a rollout body of at most 256 MiB (2^26 f32 values): fewer steps or envs",
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zero_envs_or_steps_are_refused_naming_the_key() {
        assert!(ActorsConfig::default().validate().is_ok());
        let bad = ActorsConfig {
            steps_per_env: 0,
            ..ActorsConfig::default()
        };
        let err = bad.validate().unwrap_err().to_string();
        assert!(err.contains("steps_per_env = 0"), "{err}");
        let sized = ActorsConfig {
            actors: 3,
            envs_per_actor: 2,
            steps_per_env: 5,
            ..ActorsConfig::default()
        };
        assert_eq!(sized.steps_per_iteration(), 30);
        assert_eq!(sized.local_actors(), 3);
    }

    #[test]
    fn sizes_from_a_remote_run_config_are_bounded() {
        let d = ActorsConfig::default;
        let cases = [
            (
                ActorsConfig {
                    envs_per_actor: 1_000_000_000_000,
                    ..d()
                },
                "envs_per_actor = 1000000000000",
            ),
            (
                ActorsConfig {
                    steps_per_env: usize::MAX,
                    ..d()
                },
                "steps_per_env = 18446744073709551615",
            ),
            (
                ActorsConfig {
                    actors: 1 << 40,
                    ..d()
                },
                "actors = 1099511627776",
            ),
            (ActorsConfig { local: 5000, ..d() }, "local = 5000"),
            (
                ActorsConfig {
                    max_lag: u64::MAX,
                    ..d()
                },
                "max_lag = 18446744073709551615",
            ),
            (
                ActorsConfig {
                    envs_per_actor: 4096,
                    steps_per_env: 1_000_000,
                    ..d()
                },
                "a rollout body of",
            ),
            (
                ActorsConfig {
                    elastic_wait_s: -1.0,
                    ..d()
                },
                "elastic_wait_s = -1: expected seconds from 0 to 60",
            ),
            (
                ActorsConfig {
                    elastic_wait_s: f64::NAN,
                    ..d()
                },
                "elastic_wait_s = NaN",
            ),
        ];
        for (config, needle) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("[actors] ") && err.contains(needle),
                "{needle}: {err}"
            );
        }
        // Hopper-sized widths with the defaults fit; the largest single-env batch fits too.
        assert!(d().check_body(11, 3).is_ok());
        let long = ActorsConfig {
            envs_per_actor: 1,
            steps_per_env: 1_000_000,
            ..d()
        };
        assert!(long.validate().is_ok() && long.check_body(30, 4).is_err());
        assert_eq!(MAX_ROLLOUT_BODY_BYTES / 4, 1 << 26);
    }
}
