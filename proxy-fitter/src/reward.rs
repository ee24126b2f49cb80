//! Turning a landscape into a reward:
//! `r(s, s') = g(V(s)) + β2·max(−1, min(0, (V(s) − V(s'))/Δt))`, with V clamped to
//! `[0, v_clip]` and the ascent penalty capped at `β2` per step, so that every reward lies in
//! a known range (terminal states get a value from that range; see `docs/method.md`).

use crate::config::{ProxyConfig, RewardShape};
use crate::model::{ProxyModel, ProxyScratch};

/// Largest `k`, `β2`, `v_clip` or `Δt` (in seconds) a reward transform may have, in a file
/// or in the `[proxy]` table: 1e6, far beyond any useful value, so that rewards and terminal
/// values stay finite.
pub const MAX_TRANSFORM_PARAM: f32 = 1e6;

/// The reward transform's parameters (the reward half of [`ProxyConfig`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RewardTransform {
    /// `g`.
    pub shape: RewardShape,
    /// `k` of the exp form.
    pub k: f32,
    /// `ε` of both forms.
    pub epsilon: f32,
    /// Weight of the ascent penalty.
    pub beta2: f32,
    /// V is clamped to `[0, v_clip]`.
    pub v_clip: f32,
    /// Control period `Δt` in seconds.
    pub dt_s: f32,
}

impl RewardTransform {
    /// The transform of `config` for an env with control period `dt_s`.
    pub fn from_config(config: &ProxyConfig, dt_s: f64) -> Self {
        Self {
            shape: config.shape,
            k: config.k,
            epsilon: config.epsilon,
            beta2: config.beta2,
            v_clip: config.v_clip,
            dt_s: dt_s as f32,
        }
    }

    /// What is out of range, if anything: `k`, `ε`, `v_clip` and `Δt` finite and > 0, `β2`
    /// finite and ≥ 0, `ε` at most 1 and the others at most [`MAX_TRANSFORM_PARAM`]. A
    /// transform that passes never panics, and its rewards (for any V that is not NaN) and
    /// terminal values `r/(1 − γ)` are finite: |r| ≤ 104 + 1e6.
    pub(crate) fn problem(&self) -> Option<String> {
        let named = [
            ("k", self.k, true, MAX_TRANSFORM_PARAM),
            ("epsilon", self.epsilon, true, 1.0),
            ("beta2", self.beta2, false, MAX_TRANSFORM_PARAM),
            ("v_clip", self.v_clip, true, MAX_TRANSFORM_PARAM),
            ("dt_s", self.dt_s, true, MAX_TRANSFORM_PARAM),
        ];
        for (name, x, positive, max) in named {
            let low_ok = x > 0.0 || (!positive && x == 0.0);
            if !(low_ok && x <= max) {
                let low = if positive { "0 <" } else { "0 ≤" };
                return Some(format!("{name} = {x}, expected {low} {name} ≤ {max:e}"));
            }
        }
        let (lo, hi) = (self.min_reward(), self.max_reward());
        if !(lo.is_finite() && hi.is_finite()) {
            return Some(format!(
                "the rewards span [{lo}, {hi}], expected finite bounds"
            ));
        }
        None
    }

    /// `g(x)` for a clamped `x`.
    pub fn g(&self, v: f32) -> f32 {
        let x = v.clamp(0.0, self.v_clip);
        match self.shape {
            RewardShape::Log => -(x + self.epsilon).ln(),
            RewardShape::Exp => -(1.0 - (-self.k * x * x).exp() + self.epsilon).ln(),
        }
    }

    /// The reward of a transition whose landscape values are `v_s` and `v_next`.
    pub fn reward(&self, v_s: f32, v_next: f32) -> f32 {
        let (a, b) = (v_s.clamp(0.0, self.v_clip), v_next.clamp(0.0, self.v_clip));
        self.g(a) + self.beta2 * ((a - b) / self.dt_s).clamp(-1.0, 0.0)
    }

    /// The least reward any transition can get: `g(v_clip) − β2`.
    pub fn min_reward(&self) -> f32 {
        self.g(self.v_clip) - self.beta2
    }

    /// The greatest reward: `g(0)`, at the goal, not moving away.
    pub fn max_reward(&self) -> f32 {
        self.g(0.0)
    }
}

/// A proxy model and its transform: the reward an actor computes locally.
#[derive(Debug, Clone, PartialEq)]
pub struct ProxyReward {
    /// The landscape.
    pub model: ProxyModel,
    /// The transform.
    pub transform: RewardTransform,
}

/// Reused buffers for [`ProxyReward::rewards_into`].
#[derive(Debug, Clone)]
pub struct ProxyRewardScratch {
    proxy: ProxyScratch,
    v_s: Vec<f32>,
    v_next: Vec<f32>,
}

impl ProxyReward {
    /// Buffers for batches of up to `max_batch` transitions.
    pub fn scratch(&self, max_batch: usize) -> ProxyRewardScratch {
        ProxyRewardScratch {
            proxy: self.model.scratch(max_batch),
            v_s: vec![0.0; max_batch],
            v_next: vec![0.0; max_batch],
        }
    }

    /// Writes the reward of each transition `(obs[b], next_obs[b])` into `out`
    /// (`[batch]`, both inputs `[batch][obs_dim]`). No allocation.
    ///
    /// # Panics
    /// If the lengths disagree or the batch exceeds the scratch's.
    pub fn rewards_into(
        &self,
        obs: &[f32],
        next_obs: &[f32],
        scratch: &mut ProxyRewardScratch,
        out: &mut [f32],
    ) {
        let b = out.len();
        let v_s = &mut scratch.v_s[..b];
        let v_next = &mut scratch.v_next[..b];
        self.model.values_into(obs, &mut scratch.proxy, v_s);
        self.model.values_into(next_obs, &mut scratch.proxy, v_next);
        for ((r, &a), &c) in out.iter_mut().zip(v_s.iter()).zip(v_next.iter()) {
            *r = self.transform.reward(a, c);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn transform(shape: RewardShape) -> RewardTransform {
        RewardTransform {
            shape,
            k: 2.0,
            epsilon: 0.01,
            beta2: 0.5,
            v_clip: 2.0,
            dt_s: 0.1,
        }
    }

    #[test]
    fn rewards_match_hand_computed_values() {
        let t = transform(RewardShape::Log);
        // g(0.5) = −ln(0.51); descending: no penalty.
        assert!((t.reward(0.5, 0.4) + 0.51f32.ln()).abs() < 1e-6);
        // ascending by 0.05 in 0.1 s: penalty 0.5·(−0.5).
        assert!((t.reward(0.5, 0.55) - (-(0.51f32.ln()) - 0.25)).abs() < 1e-6);
        // ascending faster is capped at 0.5·(−1).
        assert!((t.reward(0.5, 0.9) - (-(0.51f32.ln()) - 0.5)).abs() < 1e-6);
        let e = transform(RewardShape::Exp);
        let want = -(1.0 - (-2.0f32 * 0.25).exp() + 0.01).ln();
        assert!((e.reward(0.5, 0.5) - want).abs() < 1e-6);
    }

    #[test]
    fn every_reward_lies_between_min_and_max() {
        for shape in [RewardShape::Log, RewardShape::Exp] {
            let t = transform(shape);
            let (lo, hi) = (t.min_reward(), t.max_reward());
            for i in 0..40 {
                for j in 0..40 {
                    let r = t.reward(i as f32 * 0.1 - 1.0, j as f32 * 0.1 - 1.0);
                    assert!(r >= lo - 1e-5 && r <= hi + 1e-5, "{shape:?} {i} {j}: {r}");
                }
            }
            // The bounds are reached.
            assert!((t.reward(0.0, 0.0) - hi).abs() < 1e-6);
            assert!((t.reward(0.0, 2.0) - (t.g(0.0) - 0.5)).abs() < 1e-5);
            assert!((t.reward(2.0, 2.0) - 0.5 - (t.min_reward())).abs() < 1e-5);
            assert!((t.reward(2.0, 2.0) - t.g(2.0)).abs() < 1e-6);
        }
    }
}
