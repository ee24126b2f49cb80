//! Adam with bias correction and optional (L2 or decoupled) weight decay, over one flat
//! parameter slice: a step is one loop.

use serde::{Deserialize, Serialize};

/// Adam hyperparameters (defaults are PyTorch's `torch.optim.Adam`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AdamConfig {
    /// Learning rate (change it per step with [`Adam::set_lr`], e.g. from an
    /// [`LrSchedule`](crate::LrSchedule)).
    pub lr: f32,
    /// Decay of the first-moment average.
    pub beta1: f32,
    /// Decay of the second-moment average.
    pub beta2: f32,
    /// Added to the bias-corrected root second moment (PPO implementations often use 1e-5).
    pub eps: f32,
    /// Weight decay; 0 disables it.
    pub weight_decay: f32,
    /// `false`: L2 penalty added to the gradient (`torch.optim.Adam`); `true`: decoupled
    /// decay `p -= lr · weight_decay · p` (`torch.optim.AdamW`).
    pub decoupled_weight_decay: bool,
}

impl Default for AdamConfig {
    fn default() -> Self {
        Self {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
            decoupled_weight_decay: false,
        }
    }
}

/// Adam optimizer state for a flat parameter vector of fixed length.
///
/// # Examples
/// ```
/// use llpm_nn::{Adam, AdamConfig};
/// let mut params = vec![1.0f32, -2.0];
/// let mut adam = Adam::new(AdamConfig { lr: 0.1, ..AdamConfig::default() }, params.len());
/// adam.step(&mut params, &[0.5, -0.5]);
/// // The first bias-corrected step moves each parameter by about lr against its gradient.
/// assert!((params[0] - 0.9).abs() < 1e-6 && (params[1] + 1.9).abs() < 1e-6);
/// ```
#[derive(Debug, Clone, PartialEq)]
pub struct Adam {
    config: AdamConfig,
    m: Vec<f32>,
    v: Vec<f32>,
    t: u64,
}

impl Adam {
    /// Zero moments for `num_params` parameters.
    pub fn new(config: AdamConfig, num_params: usize) -> Self {
        Self {
            config,
            m: vec![0.0; num_params],
            v: vec![0.0; num_params],
            t: 0,
        }
    }

    /// Restores a saved state (for checkpoints): step count and both moment vectors.
    ///
    /// # Panics
    /// If `m` and `v` differ in length.
    pub fn from_state(config: AdamConfig, t: u64, m: Vec<f32>, v: Vec<f32>) -> Self {
        assert_eq!(m.len(), v.len(), "moment vectors differ in length");
        Self { config, m, v, t }
    }

    /// The hyperparameters.
    pub fn config(&self) -> &AdamConfig {
        &self.config
    }

    /// Sets the learning rate used by the next steps.
    pub fn set_lr(&mut self, lr: f32) {
        self.config.lr = lr;
    }

    /// Number of steps taken.
    pub fn steps(&self) -> u64 {
        self.t
    }

    /// First moments (same layout as the parameters).
    pub fn first_moment(&self) -> &[f32] {
        &self.m
    }

    /// Second moments (same layout as the parameters).
    pub fn second_moment(&self) -> &[f32] {
        &self.v
    }

    /// One bias-corrected Adam step: `params -= lr · m̂ / (sqrt(v̂) + eps)`, as
    /// `torch.optim.Adam` (or `AdamW` with decoupled decay) computes it. No allocation.
    ///
    /// # Panics
    /// If `params` or `grads` differ in length from the optimizer state.
    pub fn step(&mut self, params: &mut [f32], grads: &[f32]) {
        assert_eq!(params.len(), self.m.len(), "params length");
        assert_eq!(grads.len(), self.m.len(), "grads length");
        self.t += 1;
        let AdamConfig {
            lr,
            beta1,
            beta2,
            eps,
            weight_decay,
            decoupled_weight_decay,
        } = self.config;
        let t = self.t.min(i32::MAX as u64) as i32;
        let bias1 = 1.0 - (beta1 as f64).powi(t);
        let bias2 = 1.0 - (beta2 as f64).powi(t);
        let step_size = (lr as f64 / bias1) as f32;
        let inv_sqrt_bias2 = (1.0 / bias2.sqrt()) as f32;
        let l2 = if decoupled_weight_decay {
            0.0
        } else {
            weight_decay
        };
        let decay = if decoupled_weight_decay {
            1.0 - lr * weight_decay
        } else {
            1.0
        };
        for (((p, &g), m), v) in params
            .iter_mut()
            .zip(grads)
            .zip(&mut self.m)
            .zip(&mut self.v)
        {
            let g = g + l2 * *p;
            *m = beta1 * *m + (1.0 - beta1) * g;
            *v = beta2 * *v + (1.0 - beta2) * g * g;
            let denom = v.sqrt() * inv_sqrt_bias2 + eps;
            *p = *p * decay - step_size * *m / denom;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Adam by hand in f64 for one parameter, following the paper's algorithm.
    fn by_hand(p0: f64, grads: &[f64], lr: f64, wd: f64, decoupled: bool) -> f64 {
        let (b1, b2, eps) = (0.9f64, 0.999f64, 1e-8f64);
        let (mut p, mut m, mut v) = (p0, 0.0, 0.0);
        for (k, &g0) in grads.iter().enumerate() {
            let t = (k + 1) as i32;
            let g = if decoupled { g0 } else { g0 + wd * p };
            m = b1 * m + (1.0 - b1) * g;
            v = b2 * v + (1.0 - b2) * g * g;
            let m_hat = m / (1.0 - b1.powi(t));
            let v_hat = v / (1.0 - b2.powi(t));
            if decoupled {
                p -= lr * wd * p;
            }
            p -= lr * m_hat / (v_hat.sqrt() + eps);
        }
        p
    }

    #[test]
    fn first_step_matches_hand_computation() {
        // Step 1: m = 0.1 g, v = 0.001 g², m̂ = g, v̂ = g²: p -= lr · g / (|g| + eps).
        let mut params = vec![0.5f32, -1.0, 2.0];
        let grads = [0.2f32, -3.0, 0.0];
        let mut adam = Adam::new(
            AdamConfig {
                lr: 0.01,
                ..AdamConfig::default()
            },
            3,
        );
        adam.step(&mut params, &grads);
        let want = [
            0.5 - 0.01 * 0.2 / (0.2 + 1e-8),
            -1.0 + 0.01 * 3.0 / (3.0 + 1e-8),
            2.0,
        ];
        for (p, w) in params.iter().zip(want) {
            assert!((*p as f64 - w).abs() < 1e-7, "{p} vs {w}");
        }
        assert_eq!(adam.steps(), 1);
    }

    #[test]
    fn several_steps_match_hand_computation_with_and_without_weight_decay() {
        let grads = [0.3f64, -0.1, 0.7, 0.2, -0.4];
        for (wd, decoupled) in [(0.0, false), (0.1, false), (0.1, true)] {
            let config = AdamConfig {
                lr: 0.05,
                weight_decay: wd as f32,
                decoupled_weight_decay: decoupled,
                ..AdamConfig::default()
            };
            let mut adam = Adam::new(config, 1);
            let mut p = [1.5f32];
            for &g in &grads {
                adam.step(&mut p, &[g as f32]);
            }
            let want = by_hand(1.5, &grads, 0.05, wd, decoupled);
            assert!(
                (p[0] as f64 - want).abs() < 1e-5,
                "wd {wd} decoupled {decoupled}: {} vs {want}",
                p[0]
            );
        }
    }

    #[test]
    fn state_round_trips() {
        let mut adam = Adam::new(AdamConfig::default(), 2);
        let mut p = [0.0f32, 1.0];
        adam.step(&mut p, &[1.0, 2.0]);
        let restored = Adam::from_state(
            adam.config().clone(),
            adam.steps(),
            adam.first_moment().to_vec(),
            adam.second_moment().to_vec(),
        );
        assert_eq!(restored, adam);
    }
}
