//! The `[ppo]` table, and its checks.

use llpm_nn::{MAX_ABS_LOG_STD, MAX_LAYERS, MAX_LAYER_WIDTH};
use serde::{Deserialize, Serialize};

/// Most epochs over an iteration's samples a `[ppo]` table may ask for.
pub const MAX_EPOCHS: usize = 10_000;

/// Largest `minibatch_size` or `chunk_size`.
pub const MAX_MINIBATCH: usize = 1 << 20;

/// PPO hyperparameters: the `[ppo]` table. Defaults are those of the common PPO references
/// (cleanrl's `ppo_continuous_action.py`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PpoConfig {
    /// Adam learning rate (at the first update when annealed).
    pub lr: f32,
    /// Anneal the learning rate linearly to 0 over the run.
    pub anneal_lr: bool,
    /// Discount γ.
    pub gamma: f32,
    /// GAE λ.
    pub lambda: f32,
    /// Clip range ε of the probability ratio.
    pub clip: f32,
    /// Epochs over each iteration's samples.
    pub epochs: usize,
    /// Samples per minibatch.
    pub minibatch_size: usize,
    /// Samples per parallel gradient chunk (fixed, so results do not depend on threads).
    pub chunk_size: usize,
    /// Entropy bonus coefficient (0 for GAIfO, as the paper does).
    pub ent_coef: f32,
    /// Weight of the action-bound loss of a continuous policy: `bound_coef · Σ max(0, |μ| − 1)²`
    /// per sample, μ the policy's mean action, so that the mean stays in the action box
    /// `[−1, 1]` that the env clips to (samples beyond it act alike, so that without it PPO's
    /// surrogate has no gradient that brings an escaped mean back; docs/method.md §5). 0 (the
    /// default): no such loss. Written only when set.
    #[serde(skip_serializing_if = "is_zero")]
    pub bound_coef: f32,
    /// Value-loss coefficient.
    pub vf_coef: f32,
    /// Gradient-norm clip, applied to the policy (with its log-std) and to the critic
    /// separately.
    pub max_grad_norm: f32,
    /// Clip the value loss around the old values with the same ε (cleanrl does; it needs
    /// returns of order 1, so it is off by default, as in stable-baselines3).
    pub clip_value_loss: bool,
    /// Normalise advantages per minibatch.
    pub norm_adv: bool,
    /// Stop the epochs early once the approximate KL exceeds this (0: never).
    pub target_kl: f32,
    /// Hidden widths of the policy and value networks.
    pub hidden: Vec<usize>,
    /// Initial log-std of a continuous policy.
    pub log_std_init: f32,
    /// Correct batches collected with an older policy (`[actors] max_lag > 0`) by V-trace's
    /// truncated importance weights in their advantages and value targets (see
    /// [`vtrace_into`](crate::vtrace_into)); off, they get plain GAE and only PPO's ratio.
    /// (These three are written only when not at their defaults, so that configs and
    /// checkpoints written before them keep their bytes.)
    #[serde(skip_serializing_if = "is_true")]
    pub vtrace: bool,
    /// V-trace's ρ̄: the cap on the importance weight of each TD error.
    #[serde(skip_serializing_if = "is_one")]
    pub vtrace_rho_bar: f32,
    /// V-trace's c̄: the cap on the importance weight of the trace carried back.
    #[serde(skip_serializing_if = "is_one")]
    pub vtrace_c_bar: f32,
}

fn is_true(x: &bool) -> bool {
    *x
}

fn is_zero(x: &f32) -> bool {
    *x == 0.0
}

fn is_one(x: &f32) -> bool {
    *x == 1.0
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            lr: 3e-4,
            anneal_lr: true,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.2,
            epochs: 10,
            minibatch_size: 64,
            chunk_size: 64,
            ent_coef: 0.0,
            bound_coef: 0.0,
            vf_coef: 0.5,
            max_grad_norm: 0.5,
            clip_value_loss: false,
            norm_adv: true,
            target_kl: 0.0,
            hidden: vec![64, 64],
            log_std_init: 0.0,
            vtrace: true,
            vtrace_rho_bar: 1.0,
            vtrace_c_bar: 1.0,
        }
    }
}

// The messages of `PpoConfig::validate` spell these limits out.
const _: () = assert!(MAX_LAYERS - 1 == 15 && MAX_LAYER_WIDTH == 4096 && MAX_ABS_LOG_STD == 20.0);

/// A `[ppo]` value out of range (see [`PpoConfig::validate`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("[ppo] {field} = {value}: {expected}")]
pub struct PpoConfigError {
    /// The key.
    pub field: &'static str,
    /// Its value, as text.
    pub value: String,
    /// What is expected.
    pub expected: &'static str,
}

impl PpoConfig {
    /// Checks the table: `lr` in (0, 1], `gamma` in [0, 1), `lambda` in [0, 1], `clip` and
    /// `max_grad_norm`, `vtrace_rho_bar` and `vtrace_c_bar` finite and > 0, `ent_coef`,
    /// `bound_coef`, `vf_coef` and `target_kl` finite and ≥ 0, `epochs` 1 to 10 000, `minibatch_size` and
    /// `chunk_size` 1 to 2^20, `hidden` at most
    /// 15 layers of 1 to 4096 units, `log_std_init` within ±20. [`Ppo::new`](crate::Ppo::new)
    /// and its updates cannot panic on a table that passes.
    ///
    /// # Errors
    /// A [`PpoConfigError`] naming the first key out of range, its value and what was
    /// expected.
    pub fn validate(&self) -> Result<(), PpoConfigError> {
        let err = |field, value: String, expected| PpoConfigError {
            field,
            value,
            expected,
        };
        let within = |x: f32, lo: f32, open_low: bool, hi: f32, open_high: bool| {
            let low = if open_low { x > lo } else { x >= lo };
            let high = if open_high { x < hi } else { x <= hi };
            low && high && x.is_finite()
        };
        let positive = "expected a finite value > 0";
        let non_negative = "expected a finite value ≥ 0";
        let floats = [
            (
                "lr",
                self.lr,
                within(self.lr, 0.0, true, 1.0, false),
                "expected a learning rate in (0, 1]",
            ),
            (
                "gamma",
                self.gamma,
                within(self.gamma, 0.0, false, 1.0, true),
                "expected a discount in [0, 1)",
            ),
            (
                "lambda",
                self.lambda,
                within(self.lambda, 0.0, false, 1.0, false),
                "expected a value in [0, 1]",
            ),
            (
                "clip",
                self.clip,
                within(self.clip, 0.0, true, f32::MAX, false),
                positive,
            ),
            (
                "ent_coef",
                self.ent_coef,
                within(self.ent_coef, 0.0, false, f32::MAX, false),
                non_negative,
            ),
            (
                "bound_coef",
                self.bound_coef,
                within(self.bound_coef, 0.0, false, f32::MAX, false),
                non_negative,
            ),
            (
                "vf_coef",
                self.vf_coef,
                within(self.vf_coef, 0.0, false, f32::MAX, false),
                non_negative,
            ),
            (
                "max_grad_norm",
                self.max_grad_norm,
                within(self.max_grad_norm, 0.0, true, f32::MAX, false),
                positive,
            ),
            (
                "target_kl",
                self.target_kl,
                within(self.target_kl, 0.0, false, f32::MAX, false),
                non_negative,
            ),
            (
                "vtrace_rho_bar",
                self.vtrace_rho_bar,
                within(self.vtrace_rho_bar, 0.0, true, f32::MAX, false),
                positive,
            ),
            (
                "vtrace_c_bar",
                self.vtrace_c_bar,
                within(self.vtrace_c_bar, 0.0, true, f32::MAX, false),
                positive,
            ),
            (
                "log_std_init",
                self.log_std_init,
                self.log_std_init.abs() <= MAX_ABS_LOG_STD,
                "expected a value within ±20",
            ),
        ];
        for (field, value, ok, expected) in floats {
            if !ok {
                return Err(err(field, value.to_string(), expected));
            }
        }
        let sizes = [
            ("epochs", self.epochs, MAX_EPOCHS, "expected 1 to 10000"),
            (
                "minibatch_size",
                self.minibatch_size,
                MAX_MINIBATCH,
                "expected 1 to 1048576 (2^20)",
            ),
            (
                "chunk_size",
                self.chunk_size,
                MAX_MINIBATCH,
                "expected 1 to 1048576 (2^20)",
            ),
        ];
        for (field, value, max, expected) in sizes {
            if !(1..=max).contains(&value) {
                return Err(err(field, value.to_string(), expected));
            }
        }
        let widths_ok = self
            .hidden
            .iter()
            .all(|w| (1..=MAX_LAYER_WIDTH).contains(w));
        if self.hidden.len() >= MAX_LAYERS || !widths_ok {
            let expected = "expected at most 15 hidden layers, each of 1 to 4096 units";
            return Err(err("hidden", format!("{:?}", self.hidden), expected));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_values_are_refused_naming_the_key() {
        assert!(PpoConfig::default().validate().is_ok());
        let d = PpoConfig::default;
        let cases = [
            (PpoConfig { clip: -0.2, ..d() }, "clip = -0.2"),
            (
                PpoConfig {
                    clip: f32::NAN,
                    ..d()
                },
                "clip = NaN",
            ),
            (
                PpoConfig {
                    minibatch_size: 0,
                    ..d()
                },
                "minibatch_size = 0",
            ),
            (
                PpoConfig {
                    chunk_size: 0,
                    ..d()
                },
                "chunk_size = 0",
            ),
            (
                PpoConfig {
                    hidden: vec![0],
                    ..d()
                },
                "hidden = [0]",
            ),
            (
                PpoConfig {
                    hidden: vec![8; MAX_LAYERS],
                    ..d()
                },
                "hidden = [8",
            ),
            (
                PpoConfig {
                    hidden: vec![MAX_LAYER_WIDTH + 1],
                    ..d()
                },
                "hidden = [4097]",
            ),
            (PpoConfig { lr: 0.0, ..d() }, "lr = 0"),
            (PpoConfig { lr: 2.0, ..d() }, "lr = 2"),
            (PpoConfig { gamma: 1.0, ..d() }, "gamma = 1"),
            (PpoConfig { gamma: -0.1, ..d() }, "gamma = -0.1"),
            (PpoConfig { lambda: 1.5, ..d() }, "lambda = 1.5"),
            (PpoConfig { epochs: 0, ..d() }, "epochs = 0"),
            (
                PpoConfig {
                    ent_coef: f32::INFINITY,
                    ..d()
                },
                "ent_coef = inf",
            ),
            (
                PpoConfig {
                    vf_coef: f32::NAN,
                    ..d()
                },
                "vf_coef = NaN",
            ),
            (
                PpoConfig {
                    max_grad_norm: 0.0,
                    ..d()
                },
                "max_grad_norm = 0",
            ),
            (
                PpoConfig {
                    target_kl: -0.01,
                    ..d()
                },
                "target_kl = -0.01",
            ),
            (
                PpoConfig {
                    vtrace_rho_bar: 0.0,
                    ..d()
                },
                "vtrace_rho_bar = 0",
            ),
            (
                PpoConfig {
                    vtrace_c_bar: f32::NAN,
                    ..d()
                },
                "vtrace_c_bar = NaN",
            ),
            (
                PpoConfig {
                    log_std_init: 50.0,
                    ..d()
                },
                "log_std_init = 50",
            ),
        ];
        for (config, needle) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("[ppo] ") && err.contains(needle),
                "{needle}: {err}"
            );
        }
    }
}
