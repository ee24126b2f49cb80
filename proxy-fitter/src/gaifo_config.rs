//! The `[gaifo]` table: the discriminator's size and how it is trained, and its checks.

use serde::{Deserialize, Serialize};

use crate::config_checks as checks;
use crate::error::GaifoConfigError;

/// GAIfO hyperparameters: the `[gaifo]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaifoConfig {
    /// Hidden widths of the discriminator.
    pub hidden: Vec<usize>,
    /// Adam learning rate.
    pub lr: f32,
    /// Discriminator updates per PPO iteration in which it trains (1 or more).
    pub updates_per_iteration: usize,
    /// Expert and learner transitions per discriminator update (each).
    pub batch_size: usize,
    /// The discriminator trains in every `update_every`-th PPO iteration (the first, then
    /// every n-th); 1 trains in every one. With `updates_per_iteration` it sets the
    /// discriminator-to-policy update ratio.
    #[serde(skip_serializing_if = "is_one")]
    pub update_every: usize,
    /// Weight `γ` of a gradient penalty on expert transitions (R1, Mescheder et al. 2018):
    /// `(γ/2)·E_expert ‖∇_x z(x)‖²` added to the cross-entropy, `z` the logit and `x` the
    /// normalised `(s, s')`; 0 turns it off.
    #[serde(skip_serializing_if = "is_zero")]
    pub grad_penalty: f32,
    /// Normalise the reward the policy sees by the running mean and standard deviation of
    /// the discriminator's reward on the learner's transitions (`(r − mean) / sqrt(var +
    /// 1e-5)`, statistics updated every PPO iteration), as `imitation`'s normalised reward
    /// nets do.
    #[serde(skip_serializing_if = "is_false")]
    pub normalize_reward: bool,
}

// The keys added after checkpoints first stored this table are left out of a stored copy at
// their defaults, so that a checkpoint of a run without them is the same bytes as before.
fn is_one(n: &usize) -> bool {
    *n == 1
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

fn is_false(b: &bool) -> bool {
    !*b
}

/// Most discriminator updates per PPO iteration a `[gaifo]` table may ask for.
pub const MAX_GAIFO_UPDATES: usize = 100_000;

/// Largest `update_every` (the discriminator trains at least every this many iterations).
pub const MAX_GAIFO_UPDATE_EVERY: usize = 1_000_000;

/// Largest gradient-penalty weight.
pub const MAX_GRAD_PENALTY: f32 = 1e6;

impl GaifoConfig {
    /// Checks the table: hidden widths as a stored network allows (at most 15 layers of 1
    /// to 4096), `lr` in (0, 1], `batch_size` 1 to 2^20, `updates_per_iteration` 1 to
    /// 100 000, `update_every` 1 to 10^6, `grad_penalty` finite in [0, 10^6].
    /// [`Discriminator::new`](crate::Discriminator::new) cannot panic on a table that passes.
    ///
    /// # Errors
    /// A [`GaifoConfigError`] naming the first key out of range, its value and what was
    /// expected.
    pub fn validate(&self) -> Result<(), GaifoConfigError> {
        let err = |field, value: String, expected| GaifoConfigError {
            field,
            value,
            expected,
        };
        if let Some(expected) = checks::hidden(&self.hidden) {
            return Err(err("hidden", format!("{:?}", self.hidden), expected));
        }
        if let Some(expected) = checks::lr(self.lr) {
            return Err(err("lr", self.lr.to_string(), expected));
        }
        if let Some(expected) = checks::batch(self.batch_size) {
            return Err(err("batch_size", self.batch_size.to_string(), expected));
        }
        if !(1..=MAX_GAIFO_UPDATES).contains(&self.updates_per_iteration) {
            let value = self.updates_per_iteration.to_string();
            return Err(err(
                "updates_per_iteration",
                value,
                "expected 1 to 100000 (`update_every` trains less often than every iteration)",
            ));
        }
        if !(1..=MAX_GAIFO_UPDATE_EVERY).contains(&self.update_every) {
            let value = self.update_every.to_string();
            return Err(err(
                "update_every",
                value,
                "expected 1 to 1000000 PPO iterations",
            ));
        }
        if !checks::in_range(self.grad_penalty, 0.0, false, MAX_GRAD_PENALTY) {
            let value = self.grad_penalty.to_string();
            return Err(err(
                "grad_penalty",
                value,
                "expected a finite weight in [0, 1e6] (0: no penalty)",
            ));
        }
        Ok(())
    }
}

impl Default for GaifoConfig {
    fn default() -> Self {
        Self {
            hidden: vec![64, 64],
            lr: 3e-4,
            updates_per_iteration: 10,
            batch_size: 256,
            update_every: 1,
            grad_penalty: 0.0,
            normalize_reward: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_values_are_refused_naming_the_key() {
        assert!(GaifoConfig::default().validate().is_ok());
        let d = GaifoConfig::default;
        let cases = [
            (
                GaifoConfig {
                    hidden: vec![0],
                    ..d()
                },
                "hidden = [0]",
            ),
            (
                GaifoConfig {
                    lr: f32::NAN,
                    ..d()
                },
                "lr = NaN",
            ),
            (GaifoConfig { lr: -1.0, ..d() }, "lr = -1"),
            (
                GaifoConfig {
                    batch_size: 0,
                    ..d()
                },
                "batch_size = 0",
            ),
            (
                GaifoConfig {
                    updates_per_iteration: 1 << 40,
                    ..d()
                },
                "updates_per_iteration = 1099511627776",
            ),
            (
                GaifoConfig {
                    updates_per_iteration: 0,
                    ..d()
                },
                "updates_per_iteration = 0",
            ),
            (
                GaifoConfig {
                    update_every: 0,
                    ..d()
                },
                "update_every = 0",
            ),
            (
                GaifoConfig {
                    update_every: MAX_GAIFO_UPDATE_EVERY + 1,
                    ..d()
                },
                "update_every = 1000001",
            ),
            (
                GaifoConfig {
                    grad_penalty: -1.0,
                    ..d()
                },
                "grad_penalty = -1",
            ),
            (
                GaifoConfig {
                    grad_penalty: f32::INFINITY,
                    ..d()
                },
                "grad_penalty = inf",
            ),
            (
                GaifoConfig {
                    grad_penalty: 2e6,
                    ..d()
                },
                "grad_penalty = 2000000",
            ),
        ];
        let edges = GaifoConfig {
            updates_per_iteration: MAX_GAIFO_UPDATES,
            update_every: MAX_GAIFO_UPDATE_EVERY,
            grad_penalty: MAX_GRAD_PENALTY,
            normalize_reward: true,
            ..d()
        };
        assert!(edges.validate().is_ok());
        for (config, needle) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("[gaifo] ") && err.contains(needle),
                "{needle}: {err}"
            );
        }
    }
}
