//! Fitting a proxy model to expert transitions: minibatch Adam on the LLPM or Lyapunov-risk
//! loss, then a report of the landscape and a loud failure when it is degenerate.
//!
//! [`fit_proxy`] reads top to bottom; its stages are files: `data.rs` (trajectories left out,
//! the settle radius), `normalizer.rs` (the expert's mean and spread), `budget.rs` (updates,
//! span horizon, descent rate, learning-rate schedule), `train.rs` (the minibatch loop) and
//! `report.rs` ([`FitReport`] and the degenerate checks).

mod budget;
mod data;
mod normalizer;
mod report;
#[cfg(test)]
mod tests;
mod train;

use budget::{descent_rate, fit_updates, span_horizon};
use data::{median, scaled_distance, settle_radius, without_long_trajectories};
pub(crate) use normalizer::expert_normalizer;
use report::check_degenerate;
pub use report::{FitReport, LossTermsReport};
use train::{train, TrainData};

use crate::config::{FitGate, ProxyConfig, ProxyMethod, QuadraticScale};
use crate::dataset::ExpertDataset;
use crate::error::ProxyError;
use crate::loss::LossTerms;
use crate::model::ProxyModel;
use crate::spans::Spans;

/// What a fit learns from: the expert data and the env facts the loss needs.
#[derive(Debug, Clone, Copy)]
pub struct FitTask<'a> {
    /// Expert trajectories.
    pub dataset: &'a ExpertDataset,
    /// The equilibrium observation `s*`.
    pub goal: &'a [f32],
    /// The env's control period `Δt` in seconds.
    pub dt_s: f64,
    /// The expert's trajectories end in the goal set (termination means success), so their
    /// last states are anchored to V = 0 by `llpm`.
    pub final_is_goal: bool,
}

/// Fits (or, for `quadratic`, builds) the proxy model `config.method` on the task.
///
/// Every random choice (initialisation, minibatches) comes from `seed`.
///
/// # Errors
/// [`ProxyError::Config`] for out-of-range settings (a config that fails
/// [`ProxyConfig::validate`], a control period that is not positive) or a goal of the wrong
/// width;
/// [`ProxyError::Degenerate`] when the fitted V is constant on expert states, not larger
/// anywhere along the trajectories than at the goal, or does not decrease along most expert
/// transitions, and `config.gate` rejects such a fit (`method`: llpm and lyap-risk do,
/// llpm-paper flags it in [`FitReport::degenerate`] and returns it; `reject`; `flag`: every
/// method returns it flagged).
pub fn fit_proxy(
    task: FitTask<'_>,
    config: &ProxyConfig,
    seed: u64,
) -> Result<(ProxyModel, FitReport), ProxyError> {
    config.validate()?;
    let shortened = without_long_trajectories(task.dataset, config)?;
    let data = shortened.as_ref().unwrap_or(task.dataset);
    let left_out = task.dataset.num_trajectories() - data.num_trajectories();
    let d = data.obs_dim();
    if !(task.dt_s.is_finite() && task.dt_s > 0.0) {
        return Err(ProxyError::Config {
            field: "dt_s",
            value: task.dt_s.to_string(),
            expected: "the env's control period: finite and > 0",
        });
    }
    if task.goal.len() != d {
        return Err(ProxyError::Config {
            field: "goal",
            value: format!("{} entries", task.goal.len()),
            expected: "one entry per observation feature",
        });
    }
    if config.batch_size == 0 || (config.method != ProxyMethod::Quadratic && config.updates == 0) {
        return Err(ProxyError::Config {
            field: "batch_size/updates",
            value: format!("{}/{}", config.batch_size, config.updates),
            expected: "both at least 1",
        });
    }
    let dt = task.dt_s as f32;
    let (mean, inv_std) = expert_normalizer(data, config.std_floor);
    let obs = data.observations();
    let row = |r: usize| &obs[r * d..(r + 1) * d];

    // Settled states: within `settle_radius` × (median start distance) of s*, in units of
    // the expert's per-feature spread; where trajectories end in the goal set (success),
    // nothing settles before the end.
    let radius = settle_radius(data, task.goal, &inv_std, config, task.final_is_goal);
    let near_goal =
        |r: usize| radius > 0.0 && scaled_distance(row(r), task.goal, &inv_std) < radius;
    // Every method's report counts descents on the same moving transitions; only llpm's
    // loss anchors settled states and looks further than one step.
    let report_spans = Spans::new(data, near_goal, task.final_is_goal);
    let moving = report_spans.moving();
    let steps_per_traj = moving as f32 / data.num_trajectories() as f32;
    let (fit_spans, horizon) = if config.method == ProxyMethod::Llpm {
        (report_spans.clone(), span_horizon(config, steps_per_traj))
    } else {
        (Spans::new(data, |_| false, false), 1)
    };
    if moving == 0 {
        return Err(ProxyError::Config {
            field: "settle_radius",
            value: config.settle_radius.to_string(),
            expected: "a radius that leaves some expert transitions moving",
        });
    }
    let updates = fit_updates(config, data.num_transitions())?;
    let c = descent_rate(config, steps_per_traj, dt);

    let (mut model, report_terms) = match config.method {
        ProxyMethod::Quadratic => {
            let weights = match config.quadratic_scale {
                QuadraticScale::Identity => vec![1.0; d],
                QuadraticScale::InverseStd => inv_std.clone(),
            };
            let model = ProxyModel::quadratic(task.goal.to_vec(), weights, 1.0);
            (model, LossTerms::default())
        }
        method => {
            let t = TrainData {
                data,
                goal: task.goal,
                spans: &fit_spans,
                horizon,
                updates,
                c,
                dt,
            };
            train(method, config, &t, mean, inv_std, seed)
        }
    };

    // The landscape on expert states.
    let states = data.num_states();
    let mut v = vec![0.0f32; states];
    model.values_into(obs, &mut model.scratch(states), &mut v);
    // Scale so that V is 1 at the farthest point of a typical expert trajectory.
    let mut peaks: Vec<f32> = (0..data.num_trajectories())
        .map(|k| {
            let offset: usize = data.traj_lengths()[..k].iter().sum();
            let len = data.traj_lengths()[k];
            v[offset..offset + len]
                .iter()
                .fold(f32::NEG_INFINITY, |a, &b| a.max(b))
        })
        .collect();
    let v_peak = median(&mut peaks);
    let v_goal_raw = model.value(task.goal);
    let scale = if v_peak > v_goal_raw && v_peak > 0.0 {
        1.0 / v_peak
    } else {
        1.0
    };
    model.scale = scale;
    // One-step descents of the moving states.
    let descending = (0..report_spans.len())
        .filter(|&i| !report_spans.settled[i])
        .filter(|&i| {
            let r = report_spans.start[i];
            v[r + 1] < v[r]
        })
        .count() as f32
        / moving as f32;
    let (v_min, v_max) = v
        .iter()
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), &x| {
            (lo.min(x * scale), hi.max(x * scale))
        });
    let report = FitReport {
        method: model.method().name(),
        c,
        scale,
        updates: if config.method == ProxyMethod::Quadratic {
            0
        } else {
            updates
        },
        final_loss: report_terms.into(),
        transitions: data.num_transitions(),
        left_out,
        settled_fraction: 1.0 - moving as f32 / report_spans.len() as f32,
        v_goal: v_goal_raw * scale,
        v_min,
        v_max,
        v_peak_median: v_peak * scale,
        descending_fraction: descending,
        degenerate: None,
    };
    let mut report = report;
    match (config.method, check_degenerate(&report)) {
        (ProxyMethod::Quadratic, _) | (_, Ok(())) => {}
        (method, Err(err)) => {
            // The 60% gate is llpm's invention: the paper's method trains on its fit
            // regardless, and so does any method in an ungated ablation (`gate = "flag"`).
            let flag = match config.gate {
                FitGate::Method => method == ProxyMethod::LlpmPaper,
                FitGate::Reject => false,
                FitGate::Flag => true,
            };
            if !flag {
                return Err(err);
            }
            report.degenerate = Some(err.to_string());
        }
    }
    Ok((model, report))
}
