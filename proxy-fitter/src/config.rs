//! The `[proxy]` table: which proxy model, how it is fitted, and how it becomes a reward.

use serde::{Deserialize, Serialize};

use crate::config_checks::{batch, hidden, in_range, lr};
use crate::error::ProxyConfigError;
use crate::reward::MAX_TRANSFORM_PARAM;

/// Most fitting updates a `[proxy]` table may ask for.
pub const MAX_FIT_UPDATES: usize = 100_000_000;

/// Most passes over the data (`epochs`) a `[proxy]` table may ask for.
pub const MAX_FIT_EPOCHS: f32 = 1e6;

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

/// The form of `llpm`'s V.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VForm {
    /// `‖h(x) − h(x*)‖²/m + prior·‖x − x*‖²/d` (the default): V ≥ 0 and V(s*) = 0 by
    /// construction, at least the quadratic prior away from the data.
    #[default]
    SumOfSquares,
    /// The paper's scalar MLP output (the ablation): positivity and V(s*) = 0 only through
    /// the loss, nothing below V off the data; `sos_dim` and `quadratic_prior` are unused.
    Scalar,
}

/// How `llpm`'s rate residual `r` (`ΔV + c·k·Δt` per step, or per second) enters the loss.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RateLoss {
    /// `β1·r²` (the default, the paper's): V descends at exactly the rate `c`, no faster and
    /// no slower (with `rate_huber`, linear beyond it).
    #[default]
    Squared,
    /// `β1·max(0, r)`: V descends at least at the rate `c` and is not penalised for descending
    /// faster, the one-sided form of Lyapunov risk's descent term, so that llpm's loss and
    /// Lyapunov risk's can be compared at the same V (`rate_huber` does not apply).
    Hinge,
}

/// What a fit the degeneracy check rejects does (V constant on the expert states, nowhere
/// larger along them than at the goal, or descending along fewer than 60% of the moving
/// transitions).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitGate {
    /// Each method's own rule (the default): `llpm` and `lyap-risk` reject it (the run fails
    /// and a report counts it 0), `llpm-paper` flags it and trains on it (the paper's
    /// method has no gate).
    #[default]
    Method,
    /// Every fitted method rejects it.
    Reject,
    /// Every fitted method flags it (the fit report's `degenerate`, summary.json's
    /// `fit_degenerate`) and trains on it: an ablation row then measures the method, not
    /// the gate.
    Flag,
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
    /// Descent rate `c` (V units per second); for `lyap-risk` its margin, the Lie derivative
    /// asked for being `≤ −c`. 0 picks it from the data (`llpm` and `lyap-risk`:
    /// `1 / (L̄·Δt)`, V ≈ 1 at the start of the average expert trajectory; `llpm-paper`: 1).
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
    /// `llpm`: weight of the anchor term `V(s)²` on the settled states (1: as much as a
    /// moving sample's rate term at `beta1 = 1`); 0 leaves V there to the prior and the spans
    /// that end at them.
    pub anchor_weight: f32,
    /// `llpm`: the form of V, `sum-of-squares` or `scalar`.
    pub form: VForm,
    /// `llpm-paper` and `lyap-risk`: the form of V, `scalar` (theirs, the default) or
    /// `sum-of-squares` (llpm's, with `sos_dim` and `quadratic_prior`), so that each loss can
    /// be compared at the same V.
    #[serde(skip_serializing_if = "is_scalar")]
    pub baseline_form: VForm,
    /// How the rate residual enters the loss of `llpm` and `llpm-paper`: `squared` or
    /// `hinge`.
    #[serde(skip_serializing_if = "is_squared")]
    pub rate_loss: RateLoss,
    /// What a degenerate fit does: `method` (each method's own rule), `reject` or `flag`.
    #[serde(skip_serializing_if = "is_method_gate")]
    pub gate: FitGate,
    /// `llpm`: outputs `m` of the network `h` in `V = ‖h(x) − h(x*)‖²/m + prior·‖x − x*‖²/d`.
    pub sos_dim: usize,
    /// `llpm`: weight of the quadratic prior in that form (V ≥ prior·‖x − x*‖²/d, x the
    /// observation normalised by the expert statistics).
    pub quadratic_prior: f32,
    /// `llpm`: how many expert steps ahead the rate term may pair a state with (0: up to the
    /// next settled state or the trajectory's end, limited by `rate_horizon_frac`; 1: the
    /// paper's one-step transitions).
    pub rate_horizon: usize,
    /// `llpm`, with `rate_horizon = 0`: the spans reach at most this fraction of the mean
    /// moving length of the expert trajectories (at least one step); 0: up to the next settled
    /// state or the trajectory's end.
    pub rate_horizon_frac: f32,
    /// `llpm`: the rate residual per second as the paper writes it, `c + ΔV/(k·Δt)` over a
    /// span of k steps, instead of llpm's per expert step, `ΔV + c·k·Δt` (the ablation of
    /// that change; with `c = 1` it is the paper's rate term). False: per step.
    pub rate_per_second: bool,
    /// `llpm`: rate residuals beyond this many expert steps' descent (`c·Δt`) count linearly
    /// (a Huber loss) instead of squared; 0: squared everywhere.
    pub rate_huber: f32,
    /// `llpm`: expert trajectories longer than this many times the median length are left
    /// out of the fit (an expert that loops back to states it passed cannot be followed by a
    /// V of the state alone); 0 keeps every one, else at least 1.
    pub max_length_ratio: f32,
    /// Adam learning rate of the fit.
    pub lr: f32,
    /// Decay the learning rate linearly to 0 over the fit's updates, so that the fit ends
    /// converged rather than wherever its last minibatches left it; false: constant.
    pub lr_decay: bool,
    /// Minibatch size of the fit.
    pub batch_size: usize,
    /// Number of minibatch updates of the fit (unless `epochs` is set).
    pub updates: usize,
    /// Passes over the expert transitions: when > 0 the fit runs
    /// `ceil(epochs × transitions / batch_size)` updates instead of `updates`, so that it
    /// converges alike whether it gets 2 demonstrations or 18; 0: `updates`.
    pub epochs: f32,
    /// Quadratic proxy weights: `identity` or `inverse-std`.
    pub quadratic_scale: QuadraticScale,
    /// Floor of the per-feature expert std that normalises V's input (and the quadratic
    /// proxy's `inverse-std` weights): a feature the expert holds tighter than this is
    /// measured in units of `std_floor`, so that V cannot become far steeper along it than
    /// along a feature the expert lets drift. The default, 1e-3, only guards constant
    /// features.
    pub std_floor: f64,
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
            anchor_weight: 1.0,
            form: VForm::SumOfSquares,
            baseline_form: VForm::Scalar,
            rate_loss: RateLoss::Squared,
            gate: FitGate::Method,
            sos_dim: 16,
            quadratic_prior: 0.1,
            rate_horizon: 0,
            rate_horizon_frac: 0.0,
            rate_huber: 0.0,
            rate_per_second: false,
            max_length_ratio: 0.0,
            lr: 1e-3,
            lr_decay: false,
            batch_size: 256,
            updates: 3000,
            epochs: 0.0,
            quadratic_scale: QuadraticScale::InverseStd,
            std_floor: 1e-3,
        }
    }
}

// The keys added after run directories first recorded this table are left out of a resolved
// config at their defaults, so that a grid's record of earlier runs still matches its cells.
fn is_scalar(form: &VForm) -> bool {
    *form == VForm::Scalar
}

fn is_squared(loss: &RateLoss) -> bool {
    *loss == RateLoss::Squared
}

fn is_method_gate(gate: &FitGate) -> bool {
    *gate == FitGate::Method
}

impl ProxyConfig {
    /// The form of V that `method` fits: `form` for `llpm`, `baseline_form` for `llpm-paper`
    /// and `lyap-risk` (the quadratic proxy has neither).
    pub fn form_of(&self, method: ProxyMethod) -> VForm {
        match method {
            ProxyMethod::Llpm => self.form,
            ProxyMethod::LlpmPaper | ProxyMethod::LyapRisk | ProxyMethod::Quadratic => {
                self.baseline_form
            }
        }
    }

    /// Checks the table: hidden widths as a stored network allows (at most 15 layers of 1
    /// to 4096), `c`, `beta1`, `settle_radius`, `quadratic_prior` finite and ≥ 0, `beta2` in
    /// [0, 1e6], `k` and `v_clip` in (0, 1e6], `epsilon` in (0, 1], `rate_horizon_frac` in
    /// [0, 1], `rate_huber` in [0, 1e6], `max_length_ratio` 0 or in [1, 1e6], `std_floor` in (0, 1e6], `lr` in (0, 1],
    /// `batch_size` 1 to 2^20, `sos_dim` at most 4096, `updates` at most 10^8. A table that
    /// passes builds a fit and a reward transform that cannot panic.
    ///
    /// # Errors
    /// A [`ProxyConfigError`] naming the first key out of range, its value and what was
    /// expected.
    pub fn validate(&self) -> Result<(), ProxyConfigError> {
        let err = |field, value: String, expected| ProxyConfigError {
            field,
            value,
            expected,
        };
        if let Some(expected) = hidden(&self.hidden) {
            return Err(err("hidden", format!("{:?}", self.hidden), expected));
        }
        let non_negative = "expected a finite value ≥ 0";
        let floats = [
            (
                "c",
                self.c,
                in_range(self.c, 0.0, false, f32::MAX),
                non_negative,
            ),
            (
                "beta1",
                self.beta1,
                in_range(self.beta1, 0.0, false, f32::MAX),
                non_negative,
            ),
            (
                "beta2",
                self.beta2,
                in_range(self.beta2, 0.0, false, MAX_TRANSFORM_PARAM),
                "expected a value in [0, 1e6]",
            ),
            (
                "k",
                self.k,
                in_range(self.k, 0.0, true, MAX_TRANSFORM_PARAM),
                "expected a value in (0, 1e6]",
            ),
            (
                "epsilon",
                self.epsilon,
                in_range(self.epsilon, 0.0, true, 1.0),
                "expected a value in (0, 1]",
            ),
            (
                "v_clip",
                self.v_clip,
                in_range(self.v_clip, 0.0, true, MAX_TRANSFORM_PARAM),
                "expected a value in (0, 1e6]",
            ),
            (
                "settle_radius",
                self.settle_radius,
                in_range(self.settle_radius, 0.0, false, f32::MAX),
                non_negative,
            ),
            (
                "anchor_weight",
                self.anchor_weight,
                in_range(self.anchor_weight, 0.0, false, f32::MAX),
                non_negative,
            ),
            (
                "quadratic_prior",
                self.quadratic_prior,
                in_range(self.quadratic_prior, 0.0, false, f32::MAX),
                non_negative,
            ),
            (
                "rate_horizon_frac",
                self.rate_horizon_frac,
                in_range(self.rate_horizon_frac, 0.0, false, 1.0),
                "expected a value in [0, 1]",
            ),
            (
                "rate_huber",
                self.rate_huber,
                in_range(self.rate_huber, 0.0, false, MAX_TRANSFORM_PARAM),
                "expected a value in [0, 1e6]",
            ),
            (
                "max_length_ratio",
                self.max_length_ratio,
                self.max_length_ratio == 0.0
                    || in_range(self.max_length_ratio, 1.0, false, MAX_TRANSFORM_PARAM),
                "expected 0 (keep every trajectory) or a value in [1, 1e6]",
            ),
        ];
        for (field, value, ok, expected) in floats {
            if !ok {
                return Err(err(field, value.to_string(), expected));
            }
        }
        if !(self.std_floor > 0.0 && self.std_floor <= f64::from(MAX_TRANSFORM_PARAM)) {
            return Err(err(
                "std_floor",
                self.std_floor.to_string(),
                "expected a value in (0, 1e6]",
            ));
        }
        if let Some(expected) = lr(self.lr) {
            return Err(err("lr", self.lr.to_string(), expected));
        }
        if let Some(expected) = batch(self.batch_size) {
            return Err(err("batch_size", self.batch_size.to_string(), expected));
        }
        if self.sos_dim > llpm_nn::MAX_LAYER_WIDTH {
            return Err(err(
                "sos_dim",
                self.sos_dim.to_string(),
                "expected at most 4096",
            ));
        }
        if !(self.epochs.is_finite() && (0.0..=MAX_FIT_EPOCHS).contains(&self.epochs)) {
            return Err(err(
                "epochs",
                self.epochs.to_string(),
                "expected a value in [0, 1e6]",
            ));
        }
        if self.updates > MAX_FIT_UPDATES {
            return Err(err(
                "updates",
                self.updates.to_string(),
                "expected at most 100000000 (10^8)",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn out_of_range_values_are_refused_naming_the_key() {
        assert!(ProxyConfig::default().validate().is_ok());
        let d = ProxyConfig::default;
        let cases = [
            (
                ProxyConfig {
                    hidden: vec![0],
                    ..d()
                },
                "hidden = [0]",
            ),
            (
                ProxyConfig {
                    hidden: vec![64; 16],
                    ..d()
                },
                "hidden = [",
            ),
            (ProxyConfig { c: -1.0, ..d() }, "c = -1"),
            (
                ProxyConfig {
                    beta1: f32::NAN,
                    ..d()
                },
                "beta1 = NaN",
            ),
            (ProxyConfig { beta2: -0.1, ..d() }, "beta2 = -0.1"),
            (ProxyConfig { k: 0.0, ..d() }, "k = 0"),
            (
                ProxyConfig {
                    epsilon: 0.0,
                    ..d()
                },
                "epsilon = 0",
            ),
            (
                ProxyConfig {
                    v_clip: -1.0,
                    ..d()
                },
                "v_clip = -1",
            ),
            (
                ProxyConfig {
                    v_clip: f32::INFINITY,
                    ..d()
                },
                "v_clip = inf",
            ),
            (
                ProxyConfig {
                    settle_radius: f32::NAN,
                    ..d()
                },
                "settle_radius = NaN",
            ),
            (
                ProxyConfig {
                    anchor_weight: -0.5,
                    ..d()
                },
                "anchor_weight = -0.5",
            ),
            (
                ProxyConfig {
                    epochs: f32::NAN,
                    ..d()
                },
                "epochs = NaN",
            ),
            (ProxyConfig { epochs: 2e6, ..d() }, "epochs = 2000000"),
            (
                ProxyConfig {
                    quadratic_prior: -1.0,
                    ..d()
                },
                "quadratic_prior = -1",
            ),
            (
                ProxyConfig {
                    std_floor: 0.0,
                    ..d()
                },
                "std_floor = 0",
            ),
            (
                ProxyConfig {
                    std_floor: f64::NAN,
                    ..d()
                },
                "std_floor = NaN",
            ),
            (ProxyConfig { lr: 0.0, ..d() }, "lr = 0"),
            (
                ProxyConfig {
                    batch_size: 0,
                    ..d()
                },
                "batch_size = 0",
            ),
            (
                ProxyConfig {
                    batch_size: 1 << 40,
                    ..d()
                },
                "batch_size = 1099511627776",
            ),
            (
                ProxyConfig {
                    sos_dim: 1 << 20,
                    ..d()
                },
                "sos_dim = 1048576",
            ),
            (
                ProxyConfig {
                    updates: usize::MAX,
                    ..d()
                },
                "updates = 18446744073709551615",
            ),
        ];
        for (config, needle) in cases {
            let err = config.validate().unwrap_err().to_string();
            assert!(
                err.starts_with("[proxy] ") && err.contains(needle),
                "{needle}: {err}"
            );
        }
    }
}
