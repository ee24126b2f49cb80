//! The fit's budget: how many minibatch updates, how far the rate term looks, the descent
//! rate, the learning-rate schedule and the updates the report averages over.

use crate::config::{ProxyConfig, ProxyMethod, RateLoss, MAX_FIT_UPDATES};
use crate::error::ProxyError;
use crate::loss::LlpmLossParams;

/// The fit's update count: `updates`, or with `epochs > 0` that many passes over
/// `transitions` in minibatches of `batch_size` (rounded up, at most [`MAX_FIT_UPDATES`]).
pub(super) fn fit_updates(config: &ProxyConfig, transitions: usize) -> Result<usize, ProxyError> {
    if config.epochs <= 0.0 {
        return Ok(config.updates);
    }
    let updates = (f64::from(config.epochs) * transitions as f64 / config.batch_size as f64).ceil();
    if updates > MAX_FIT_UPDATES as f64 {
        return Err(ProxyError::Config {
            field: "epochs",
            value: format!(
                "{} ({updates} updates for {transitions} transitions)",
                config.epochs
            ),
            expected: "at most 10^8 updates",
        });
    }
    Ok((updates as usize).max(1))
}

/// How many expert steps ahead `llpm`'s rate term may look (0: to the span's end):
/// `rate_horizon`, or where that is 0, `rate_horizon_frac` × the mean moving length of a
/// trajectory (at least 1 step).
pub(super) fn span_horizon(config: &ProxyConfig, steps_per_traj: f32) -> usize {
    if config.rate_horizon == 0 && config.rate_horizon_frac > 0.0 {
        ((config.rate_horizon_frac * steps_per_traj).round() as usize).max(1)
    } else {
        config.rate_horizon
    }
}

/// The descent rate `c` (V units per second): `c`, or where that is 0, 1 for `llpm-paper`
/// and otherwise one V unit over the mean moving trajectory (`steps_per_traj` steps of `dt`).
pub(super) fn descent_rate(config: &ProxyConfig, steps_per_traj: f32, dt: f32) -> f32 {
    if config.c > 0.0 {
        config.c
    } else if config.method == ProxyMethod::LlpmPaper {
        1.0
    } else {
        1.0 / (steps_per_traj * dt)
    }
}

/// The LLPM loss's parameters of `method` with descent rate `c` and control period `dt`: llpm's
/// rate residual per expert step unless `rate_per_second` (and llpm-paper's always per second),
/// the Huber threshold of `rate_huber` steps' descent in the residual's own units (`c·Δt` per
/// step, `c` per second).
pub(super) fn loss_params(
    method: ProxyMethod,
    config: &ProxyConfig,
    c: f32,
    dt: f32,
) -> LlpmLossParams {
    LlpmLossParams {
        c,
        beta1: config.beta1,
        dt_s: dt,
        per_step: method == ProxyMethod::Llpm && !config.rate_per_second,
        huber: match (method, config.rate_per_second) {
            (ProxyMethod::Llpm, false) => config.rate_huber * c * dt,
            (ProxyMethod::Llpm, true) => config.rate_huber * c,
            _ => 0.0,
        },
        anchor: config.anchor_weight,
        hinge: config.rate_loss == RateLoss::Hinge,
    }
}

/// The learning rate of update `update` of `updates` with `lr_decay`: linear from `lr` to 0.
pub(super) fn decayed_lr(lr: f32, update: usize, updates: usize) -> f32 {
    lr * (1.0 - update as f32 / updates as f32)
}

/// The first update of the last tenth (at least one update), whose loss terms the report
/// averages.
pub(super) fn report_tail_start(updates: usize) -> usize {
    updates - (updates / 10).max(1)
}
