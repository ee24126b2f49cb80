//! The `[proxy]` table: which proxy model, how it is fitted, and how it becomes a reward.

use serde::{Deserialize, Serialize};

/// Which model turns expert states into a Lyapunov-like landscape `V(s)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProxyMethod {
    /// LSO-LLPM with llpm's conditioning: V in a sum-of-squares form with a quadratic prior
    /// (zero at `s*`, positive, growing off the data), the rate term in units of one expert
    /// step with `c` chosen so that V spans about [0, 1] on expert states, and settled
    /// transitions anchored to 0 instead of forced to descend (see `docs/method.md`).
    Llpm,
    /// The paper's loss exactly as written, with `c` and `β1` as configured.
    LlpmPaper,
    /// Neural Lyapunov Control's Lyapunov risk, `L_fV` by finite difference.
    LyapRisk,
    /// `V(s) = ‖W(s − s*)‖²`, no fitting.
    Quadratic,
}

impl ProxyMethod {
    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            ProxyMethod::Llpm => "llpm",
            ProxyMethod::LlpmPaper => "llpm-paper",
            ProxyMethod::LyapRisk => "lyap-risk",
            ProxyMethod::Quadratic => "quadratic",
        }
    }

    /// Parses a name written by [`ProxyMethod::name`].
    pub fn from_name(name: &str) -> Option<Self> {
        [
            ProxyMethod::Llpm,
            ProxyMethod::LlpmPaper,
            ProxyMethod::LyapRisk,
            ProxyMethod::Quadratic,
        ]
        .into_iter()
        .find(|m| m.name() == name)
    }
}

/// The convex transform `g` of the reward `g(V(s)) + β2·min(0, ΔV descent rate)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RewardShape {
    /// `g(x) = −log(x + ε)`.
    Log,
    /// `g(x) = −log(1 − exp(−k·x²) + ε)`.
    Exp,
}

/// Per-feature weights of the quadratic proxy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum QuadraticScale {
    /// `W = I`.
    Identity,
    /// `W = diag(1 / std)` of the expert states.
    InverseStd,
}

/// Proxy-model hyperparameters: the `[proxy]` table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProxyConfig {
    /// Proxy model: `llpm`, `llpm-paper`, `lyap-risk` or `quadratic`.
    pub method: ProxyMethod,
    /// Hidden layer widths of the V network.
    pub hidden: Vec<usize>,
    /// Descent rate `c` (V units per second). 0 picks it from the data (`llpm`: V ≈ 1 at the
    /// start of the average expert trajectory; `llpm-paper`: 1).
    pub c: f32,
    /// Weight `β1` of the rate term.
    pub beta1: f32,
    /// Weight `β2` of the reward's ascent penalty (capped at `β2` per step).
    pub beta2: f32,
    /// Reward transform `g`: `log` or `exp`.
    pub shape: RewardShape,
    /// `k` of the `exp` transform.
    pub k: f32,
    /// `ε` keeping `g` finite.
    pub epsilon: f32,
    /// V is clamped to `[0, v_clip]` before `g`; the reward's range follows from it. Large, so
    /// that the reward still slopes towards the goal far from the expert data.
    pub v_clip: f32,
    /// `llpm`: states within this factor × the median distance of the trajectories' first
    /// states from `s*` (in expert-std units) count as settled and are anchored to V = 0
    /// instead of the rate term; 0 disables it. Unused where trajectories end in the goal set
    /// (termination means success).
    pub settle_radius: f32,
    /// `llpm`: outputs `m` of the network `h` in `V = ‖h(x) − h(x*)‖²/m + prior·‖x − x*‖²/d`.
    pub sos_dim: usize,
    /// `llpm`: weight of the quadratic prior in that form (V ≥ prior·‖x − x*‖²/d, x the
    /// observation normalised by the expert statistics).
    pub quadratic_prior: f32,
    /// `llpm`: how many expert steps ahead the rate term may pair a state with (0: up to the
    /// next settled state or the trajectory's end; 1: the paper's one-step transitions).
    pub rate_horizon: usize,
    /// Adam learning rate of the fit.
    pub lr: f32,
    /// Minibatch size of the fit.
    pub batch_size: usize,
    /// Number of minibatch updates of the fit.
    pub updates: usize,
    /// Quadratic proxy weights: `identity` or `inverse-std`.
    pub quadratic_scale: QuadraticScale,
}

impl Default for ProxyConfig {
    fn default() -> Self {
        Self {
            method: ProxyMethod::Llpm,
            hidden: vec![64, 64],
            c: 0.0,
            beta1: 1.0,
            beta2: 0.1,
            shape: RewardShape::Log,
            k: 1.0,
            epsilon: 1e-2,
            v_clip: 100.0,
            settle_radius: 0.3,
            sos_dim: 16,
            quadratic_prior: 0.1,
            rate_horizon: 0,
            lr: 1e-3,
            batch_size: 256,
            updates: 3000,
            quadratic_scale: QuadraticScale::InverseStd,
        }
    }
}
