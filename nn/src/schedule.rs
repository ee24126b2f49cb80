//! Learning-rate schedules: constant, or linear decay over a number of updates.

use serde::{Deserialize, Serialize};

/// A learning rate as a function of the update index (0-based).
///
/// In TOML: `{ kind = "constant", lr = 3e-4 }` or
/// `{ kind = "linear_decay", start = 3e-4, end = 0.0, steps = 500 }`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum LrSchedule {
    /// The same rate for every update.
    Constant {
        /// The rate.
        lr: f32,
    },
    /// `start` at update 0, falling linearly to `end` at update `steps`, then `end`
    /// (cleanrl's PPO annealing is `start = lr, end = 0, steps = num_updates`).
    LinearDecay {
        /// Rate at update 0.
        start: f32,
        /// Rate from update `steps` on.
        end: f32,
        /// Number of updates the decay lasts.
        steps: u64,
    },
}

impl LrSchedule {
    /// The rate for update `step` (0-based).
    ///
    /// # Examples
    /// ```
    /// use llpm_nn::LrSchedule;
    /// let s = LrSchedule::LinearDecay { start: 1.0, end: 0.0, steps: 4 };
    /// assert_eq!([s.lr(0), s.lr(1), s.lr(4), s.lr(9)], [1.0, 0.75, 0.0, 0.0]);
    /// ```
    pub fn lr(&self, step: u64) -> f32 {
        match *self {
            LrSchedule::Constant { lr } => lr,
            LrSchedule::LinearDecay { start, end, steps } => {
                if steps == 0 || step >= steps {
                    end
                } else {
                    let frac = step as f64 / steps as f64;
                    (start as f64 + (end as f64 - start as f64) * frac) as f32
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_and_linear_decay() {
        assert_eq!(LrSchedule::Constant { lr: 0.1 }.lr(1000), 0.1);
        let s = LrSchedule::LinearDecay {
            start: 3e-4,
            end: 1e-4,
            steps: 2,
        };
        assert_eq!(s.lr(0), 3e-4);
        assert!((s.lr(1) - 2e-4).abs() < 1e-10);
        assert_eq!(s.lr(2), 1e-4);
        let json = serde_json::to_string(&s).unwrap();
        assert_eq!(serde_json::from_str::<LrSchedule>(&json).unwrap(), s);
    }
}
