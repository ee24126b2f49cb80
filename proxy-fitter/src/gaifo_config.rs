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
    /// Discriminator updates per PPO iteration.
    pub updates_per_iteration: usize,
    /// Expert and learner transitions per discriminator update (each).
    pub batch_size: usize,
}

/// Most discriminator updates per PPO iteration a `[gaifo]` table may ask for.
pub const MAX_GAIFO_UPDATES: usize = 100_000;

impl GaifoConfig {
    /// Checks the table: hidden widths as a stored network allows (at most 15 layers of 1
    /// to 4096), `lr` in (0, 1], `batch_size` 1 to 2^20, `updates_per_iteration` at most
    /// 100 000. [`Discriminator::new`](crate::Discriminator::new) cannot panic on a table that passes.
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
        if self.updates_per_iteration > MAX_GAIFO_UPDATES {
            let value = self.updates_per_iteration.to_string();
            return Err(err(
                "updates_per_iteration",
                value,
                "expected at most 100000",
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
        ];
        for (config, needle) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("[gaifo] ") && err.contains(needle),
                "{needle}: {err}"
            );
        }
    }
}
