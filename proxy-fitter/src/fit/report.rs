//! What a fit reports: [`FitReport`], its loss terms, and the checks that call a fitted
//! landscape degenerate.

use crate::error::ProxyError;
use crate::loss::LossTerms;

/// How a fit went, printed by `llpm fit` and stored beside the model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FitReport {
    /// Method name.
    pub method: &'static str,
    /// The descent rate used (V units per second, before `scale`).
    pub c: f32,
    /// The factor that puts V at 1 at the farthest point of a typical expert trajectory.
    pub scale: f32,
    /// Minibatch updates run.
    pub updates: usize,
    /// Loss terms averaged over the last tenth of the updates.
    pub final_loss: LossTermsReport,
    /// Expert transitions used.
    pub transitions: usize,
    /// Expert trajectories left out for their length (`max_length_ratio`).
    #[serde(skip_serializing_if = "is_zero")]
    pub left_out: usize,
    /// Fraction of transitions counted as settled (anchored to 0 instead of descending).
    pub settled_fraction: f32,
    /// V at the goal.
    pub v_goal: f32,
    /// Minimum V over expert states.
    pub v_min: f32,
    /// Maximum V over expert states.
    pub v_max: f32,
    /// Median over trajectories of the largest V along each (1 after scaling).
    pub v_peak_median: f32,
    /// Fraction of moving expert transitions along which V decreases.
    pub descending_fraction: f32,
    /// Why the fit is degenerate, where the gate flags it instead of rejecting it
    /// (`proxy.gate`: `llpm-paper` by default, whose fit is kept and trained on, as the
    /// paper's method would, so that the baseline reports what it actually scores; every
    /// fitted method with `gate = "flag"`); with the default gate every other learned method
    /// refuses a degenerate fit.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub degenerate: Option<String>,
}

/// [`LossTerms`] as a serialisable record.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LossTermsReport {
    /// `V(s*)²`.
    pub goal: f32,
    /// Positivity term.
    pub positivity: f32,
    /// Rate / descent term.
    pub rate: f32,
    /// Settled-anchor term.
    pub anchor: f32,
    /// Total.
    pub total: f32,
}

impl From<LossTerms> for LossTermsReport {
    fn from(t: LossTerms) -> Self {
        Self {
            goal: t.goal,
            positivity: t.positivity,
            rate: t.rate,
            anchor: t.anchor,
            total: t.total,
        }
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

pub(super) fn check_degenerate(r: &FitReport) -> Result<(), ProxyError> {
    // Written as positive checks so that a NaN fails them.
    let varies = r.v_max - r.v_min > 1e-3 * r.v_max.abs().max(1e-3);
    let peaks_above_goal = r.v_peak_median > r.v_goal + 0.1;
    let reason = if !varies {
        Some("V is constant on the expert states".to_string())
    } else if !peaks_above_goal {
        Some("V along the expert trajectories is nowhere larger than at the goal".to_string())
    } else if r.descending_fraction < 0.6 {
        Some(format!(
            "V decreases along only {:.0}% of the moving expert transitions (at least 60% expected)",
            r.descending_fraction * 100.0
        ))
    } else {
        None
    };
    match reason {
        None => Ok(()),
        Some(reason) => Err(ProxyError::Degenerate {
            method: r.method,
            reason,
            v_goal: r.v_goal,
            v_min: r.v_min,
            v_max: r.v_max,
            descending: r.descending_fraction * 100.0,
        }),
    }
}
