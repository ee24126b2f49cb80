//! Fitting a proxy model to expert transitions: minibatch Adam on the LLPM or Lyapunov-risk
//! loss, then a report of the landscape and a loud failure when it is degenerate.

use llpm_nn::{clip_grad_norm, Activation, Adam, AdamConfig, Init, Mlp};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::config::{ProxyConfig, ProxyMethod, QuadraticScale, VForm, MAX_FIT_UPDATES};
use crate::dataset::ExpertDataset;
use crate::error::ProxyError;
use crate::loss::{llpm_loss, lyap_risk_loss, LlpmLossParams, LossTerms};
use crate::model::{sos_raw, ProxyModel};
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
    /// Why the fit is degenerate, for `llpm-paper` (whose fit is kept and trained on, as the
    /// paper's method would, so that the baseline reports what it actually scores); every
    /// other learned method refuses a degenerate fit instead.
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

/// Per-feature mean and `1/std` of the expert states, the std floored at `std_floor`.
pub(crate) fn expert_normalizer(dataset: &ExpertDataset, std_floor: f64) -> (Vec<f32>, Vec<f32>) {
    let d = dataset.obs_dim();
    let n = dataset.num_states() as f64;
    let mut mean = vec![0.0f64; d];
    for s in dataset.observations().chunks_exact(d) {
        for i in 0..d {
            mean[i] += s[i] as f64 / n;
        }
    }
    let mut var = vec![0.0f64; d];
    for s in dataset.observations().chunks_exact(d) {
        for i in 0..d {
            var[i] += (s[i] as f64 - mean[i]).powi(2) / n;
        }
    }
    let inv_std = var
        .iter()
        .map(|v| 1.0 / v.sqrt().max(std_floor) as f32)
        .collect();
    (mean.iter().map(|&m| m as f32).collect(), inv_std)
}

/// How many expert steps ahead `llpm`'s rate term may look (0: to the span's end):
/// `rate_horizon`, or where that is 0, `rate_horizon_frac` × the mean moving length of a
/// trajectory (at least 1 step).
fn span_horizon(config: &ProxyConfig, steps_per_traj: f32) -> usize {
    if config.rate_horizon == 0 && config.rate_horizon_frac > 0.0 {
        ((config.rate_horizon_frac * steps_per_traj).round() as usize).max(1)
    } else {
        config.rate_horizon
    }
}

fn is_zero(n: &usize) -> bool {
    *n == 0
}

/// `llpm`'s fit data: without the trajectories longer than `max_length_ratio` × the median
/// length, or `None` when that leaves out none (or the ratio is 0, or the method another).
fn without_long_trajectories(
    data: &ExpertDataset,
    config: &ProxyConfig,
) -> Result<Option<ExpertDataset>, ProxyError> {
    if config.method != ProxyMethod::Llpm || config.max_length_ratio == 0.0 {
        return Ok(None);
    }
    let mut lengths: Vec<f32> = data.traj_lengths().iter().map(|&n| n as f32).collect();
    let limit = config.max_length_ratio * median(&mut lengths);
    let keep = |k: usize| data.traj_lengths()[k] as f32 <= limit;
    if (0..data.num_trajectories()).all(keep) {
        return Ok(None);
    }
    // The median trajectory and every shorter one stay (ratio >= 1), so the rest is a dataset.
    let (mut obs, mut kept) = (Vec::new(), Vec::new());
    for k in (0..data.num_trajectories()).filter(|&k| keep(k)) {
        obs.extend_from_slice(data.trajectory(k));
        kept.push(data.traj_lengths()[k]);
    }
    ExpertDataset::new(obs, data.obs_dim(), kept)
        .map(Some)
        .map_err(|e| ProxyError::Config {
            field: "max_length_ratio",
            value: format!("{} ({e})", config.max_length_ratio),
            expected: "a ratio that keeps a dataset with at least one transition",
        })
}

/// The fit's update count: `updates`, or with `epochs > 0` that many passes over
/// `transitions` in minibatches of `batch_size` (rounded up, at most [`MAX_FIT_UPDATES`]).
fn fit_updates(config: &ProxyConfig, transitions: usize) -> Result<usize, ProxyError> {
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

fn median(values: &mut [f32]) -> f32 {
    values.sort_by(f32::total_cmp);
    values[values.len() / 2]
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
/// transitions.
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
    // the expert's per-feature spread.
    let dist = |s: &[f32]| -> f32 {
        s.iter()
            .zip(task.goal)
            .zip(&inv_std)
            .map(|((&x, &g), &w)| ((x - g) * w).powi(2))
            .sum::<f32>()
            .sqrt()
    };
    // Settled: within `settle_radius` × the median distance of the trajectories' first states
    // from s*. Where trajectories end in the goal set (success), nothing settles before the
    // end.
    let radius = if task.final_is_goal {
        0.0
    } else {
        let mut start_dist: Vec<f32> = (0..data.num_trajectories())
            .map(|k| dist(&data.trajectory(k)[..d]))
            .collect();
        config.settle_radius * median(&mut start_dist)
    };
    let near_goal = |r: usize| radius > 0.0 && dist(row(r)) < radius;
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
    let c = if config.c > 0.0 {
        config.c
    } else if config.method == ProxyMethod::LlpmPaper {
        1.0
    } else {
        1.0 / (steps_per_traj * dt)
    };

    let mut report_terms = LossTerms::default();
    let mut model = match config.method {
        ProxyMethod::Quadratic => {
            let weights = match config.quadratic_scale {
                QuadraticScale::Identity => vec![1.0; d],
                QuadraticScale::InverseStd => inv_std.clone(),
            };
            ProxyModel::quadratic(task.goal.to_vec(), weights, 1.0)
        }
        method => {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            // llpm: the sum-of-squares form with m outputs (unless `form = "scalar"`); the
            // others: one scalar output.
            let m = if method == ProxyMethod::Llpm && config.form == VForm::SumOfSquares {
                config.sos_dim.max(2)
            } else {
                1
            };
            let prior = config.quadratic_prior;
            let mut sizes = vec![d];
            sizes.extend(&config.hidden);
            sizes.push(m);
            let mut acts = vec![Activation::Tanh; config.hidden.len()];
            acts.push(Activation::Identity);
            let mut net =
                Mlp::with_init(&sizes, &acts, Init::XavierUniform { gain: 1.0 }, &mut rng);
            let b = config.batch_size;
            let rows = 2 * b + 1;
            let mut scratch = net.scratch(rows);
            let mut x = vec![0.0f32; rows * d];
            let mut raw = vec![0.0f32; rows * d];
            let mut v = vec![0.0f32; rows];
            let mut d_v = vec![0.0f32; rows];
            let mut d_y = vec![0.0f32; rows * m];
            let mut grad = vec![0.0f32; net.num_params()];
            let mut mask = vec![false; b];
            let mut steps = vec![1.0f32; b];
            let mut adam = Adam::new(
                AdamConfig {
                    lr: config.lr,
                    ..AdamConfig::default()
                },
                net.num_params(),
            );
            let params = LlpmLossParams {
                c,
                beta1: config.beta1,
                dt_s: dt,
                per_step: method == ProxyMethod::Llpm && !config.rate_per_second,
                // `rate_huber` steps' descent: c·Δt per step, c per second.
                huber: match (method, config.rate_per_second) {
                    (ProxyMethod::Llpm, false) => config.rate_huber * c * dt,
                    (ProxyMethod::Llpm, true) => config.rate_huber * c,
                    _ => 0.0,
                },
                anchor: config.anchor_weight,
            };
            let shell = ProxyModel::mlp(
                method,
                task.goal.to_vec(),
                mean.clone(),
                inv_std.clone(),
                net.clone(),
                prior,
            );
            let tail_start = updates - (updates / 10).max(1);
            for update in 0..updates {
                for j in 0..b {
                    let (now, later, k, settled) = fit_spans.sample(&mut rng, horizon);
                    raw[j * d..][..d].copy_from_slice(row(now));
                    raw[(b + j) * d..][..d].copy_from_slice(row(later));
                    mask[j] = settled;
                    steps[j] = k as f32;
                }
                raw[2 * b * d..].copy_from_slice(task.goal);
                shell.normalize_into(&raw, &mut x);
                let y = net.forward(&x, rows, &mut scratch);
                let (h_goal, x_goal) = (&y[2 * b * m..], &x[2 * b * d..]);
                for (r, vr) in v.iter_mut().enumerate() {
                    *vr = if m == 1 {
                        y[r]
                    } else {
                        sos_raw(&y[r * m..][..m], h_goal, &x[r * d..][..d], x_goal, prior)
                    };
                }
                let (v_s, rest) = v.split_at(b);
                let (v_next, v_goal) = rest.split_at(b);
                let (d_s, d_rest) = d_v.split_at_mut(b);
                let (d_next, d_goal) = d_rest.split_at_mut(b);
                let (terms, dg) = if method == ProxyMethod::LyapRisk {
                    lyap_risk_loss(v_s, v_next, v_goal[0], dt, c, d_s, d_next)
                } else {
                    d_next.fill(0.0); // gradient stopped through V(s')
                    llpm_loss(v_s, v_next, &steps, &mask, v_goal[0], &params, d_s)
                };
                d_goal[0] = dg;
                if m == 1 {
                    d_y.copy_from_slice(&d_v);
                } else {
                    // V_r = ‖h_r − h*‖²/m + prior term: ∂V_r/∂h_r = 2(h_r − h*)/m and the
                    // goal row collects −Σ_r of the same.
                    d_y.fill(0.0);
                    let (rows_dy, goal_dy) = d_y.split_at_mut(2 * b * m);
                    for r in 0..2 * b {
                        let k = 2.0 * d_v[r] / m as f32;
                        for j in 0..m {
                            let g = k * (y[r * m + j] - h_goal[j]);
                            rows_dy[r * m + j] = g;
                            goal_dy[j] -= g;
                        }
                    }
                }
                grad.fill(0.0);
                net.backward(&x, &d_y, &mut scratch, &mut grad, None);
                clip_grad_norm(&mut [&mut grad[..]], 10.0);
                if config.lr_decay {
                    adam.set_lr(config.lr * (1.0 - update as f32 / updates as f32));
                }
                adam.step(net.params_mut(), &grad);
                if update >= tail_start {
                    report_terms.add_scaled(&terms, 1.0 / (updates - tail_start) as f32);
                }
            }
            ProxyModel::mlp(method, task.goal.to_vec(), mean, inv_std, net, prior)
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
        // The 60% gate is llpm's invention: the paper's method trains on its fit regardless.
        (ProxyMethod::LlpmPaper, Err(err)) => report.degenerate = Some(err.to_string()),
        (_, Err(err)) => return Err(err),
    }
    Ok((model, report))
}

fn check_degenerate(r: &FitReport) -> Result<(), ProxyError> {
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

#[cfg(test)]
mod tests {
    use super::*;

    /// A 2-D system that contracts to the origin: s' = 0.9 s, from several starts.
    fn contracting_dataset() -> ExpertDataset {
        let starts = [
            [1.0f32, 0.0],
            [0.0, -1.0],
            [-0.7, 0.7],
            [0.5, 0.9],
            [-1.0, -0.3],
        ];
        let mut obs = Vec::new();
        for s0 in starts {
            let mut s = s0;
            for _ in 0..30 {
                obs.extend_from_slice(&s);
                s = [0.9 * s[0], 0.9 * s[1]];
            }
        }
        ExpertDataset::new(obs, 2, vec![30; 5]).unwrap()
    }

    #[test]
    fn epochs_set_the_updates_from_the_number_of_transitions() {
        let config = |epochs: f32| ProxyConfig {
            epochs,
            updates: 500,
            batch_size: 256,
            ..ProxyConfig::default()
        };
        assert_eq!(fit_updates(&config(0.0), 1000).unwrap(), 500);
        // 2 passes over 1000 transitions in minibatches of 256: 7.8, rounded up.
        assert_eq!(fit_updates(&config(2.0), 1000).unwrap(), 8);
        assert_eq!(fit_updates(&config(2.0), 9000).unwrap(), 71);
        assert_eq!(fit_updates(&config(1e-6), 10).unwrap(), 1);
        let err = fit_updates(&config(1e6), 1 << 40).unwrap_err().to_string();
        assert!(err.contains("epochs") && err.contains("10^8"), "{err}");
        // The count the fit ran goes into its report.
        let data = contracting_dataset();
        let task = FitTask {
            dataset: &data,
            goal: &[0.0, 0.0],
            dt_s: 0.1,
            final_is_goal: false,
        };
        let quick = ProxyConfig {
            epochs: 100.0,
            batch_size: 64,
            ..ProxyConfig::default()
        };
        let (_, report) = fit_proxy(task, &quick, 0).unwrap();
        assert_eq!(report.updates, (100 * 145usize).div_ceil(64));
    }

    /// The median over trajectories of `model.value` at each trajectory's first state: where
    /// V peaks along a contracting trajectory, so where the scale puts it at 1.
    fn median_start_value(model: &ProxyModel, data: &ExpertDataset) -> f32 {
        let d = data.obs_dim();
        let mut offset = 0;
        let mut starts = Vec::new();
        for &len in data.traj_lengths() {
            starts.push(model.value(&data.observations()[offset * d..(offset + 1) * d]));
            offset += len;
        }
        median(&mut starts)
    }

    fn task(data: &ExpertDataset) -> FitTask<'_> {
        FitTask {
            dataset: data,
            goal: &[0.0, 0.0],
            dt_s: 0.1,
            final_is_goal: false,
        }
    }

    #[test]
    fn llpm_fit_descends_along_expert_trajectories_and_is_zero_at_the_goal() {
        let data = contracting_dataset();
        let config = ProxyConfig {
            updates: 1500,
            ..ProxyConfig::default()
        };
        let (model, report) = fit_proxy(task(&data), &config, 7).unwrap();
        assert!(report.descending_fraction > 0.9, "{report:?}");
        assert!(report.v_goal.abs() < 0.1, "{report:?}");
        assert!((report.v_peak_median - 1.0).abs() < 1e-4);
        // The stored model, not only the report, is scaled: 1 at the starts (where V peaks), 0
        // at the goal.
        let start = median_start_value(&model, &data);
        assert!((start - 1.0).abs() < 1e-4, "median V at the starts {start}");
        let at_goal = model.value(&[0.0, 0.0]);
        assert!(at_goal.abs() < 0.1, "V at the goal {at_goal}");
        assert!(model.value(&[0.8, 0.0]) > model.value(&[0.2, 0.0]));
    }

    #[test]
    fn the_span_horizon_is_a_fraction_of_the_mean_trajectory_unless_set_in_steps() {
        let frac = |f: f32, steps: usize| ProxyConfig {
            rate_horizon_frac: f,
            rate_horizon: steps,
            ..ProxyConfig::default()
        };
        assert_eq!(span_horizon(&frac(0.25, 0), 73.0), 18);
        assert_eq!(span_horizon(&frac(0.25, 0), 2.0), 1, "at least one step");
        assert_eq!(span_horizon(&frac(0.0, 0), 73.0), 0, "0: to the span's end");
        assert_eq!(
            span_horizon(&frac(0.25, 1), 73.0),
            1,
            "steps win over the fraction"
        );
    }

    #[test]
    fn same_seed_gives_the_same_bits() {
        let data = contracting_dataset();
        let config = ProxyConfig {
            updates: 200,
            ..ProxyConfig::default()
        };
        let (a, _) = fit_proxy(task(&data), &config, 3).unwrap_or_else(|e| panic!("{e}"));
        let (b, _) = fit_proxy(task(&data), &config, 3).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn lr_decay_changes_the_fit_and_keeps_it_reproducible() {
        let data = contracting_dataset();
        let constant = ProxyConfig {
            updates: 200,
            ..ProxyConfig::default()
        };
        let decay = ProxyConfig {
            lr_decay: true,
            ..constant.clone()
        };
        let fit = |config: &ProxyConfig| fit_proxy(task(&data), config, 3).unwrap().0;
        assert_ne!(fit(&constant), fit(&decay));
        assert_eq!(fit(&decay), fit(&decay));
    }

    #[test]
    fn the_scalar_form_fits_the_networks_own_output_without_the_sum_of_squares() {
        let data = contracting_dataset();
        let fit = |form: VForm| {
            let config = ProxyConfig {
                form,
                updates: 1500,
                ..ProxyConfig::default()
            };
            fit_proxy(task(&data), &config, 7).unwrap()
        };
        let (sos, _) = fit(VForm::SumOfSquares);
        let (scalar, report) = fit(VForm::Scalar);
        // The sum of squares is exactly 0 at the goal by construction; the scalar output is
        // pulled towards 0 only by the loss's goal term.
        assert_eq!(sos.value(&[0.0, 0.0]), 0.0);
        let at_goal = scalar.value(&[0.0, 0.0]);
        assert!(at_goal != 0.0 && at_goal.abs() < 0.2, "V(s*) = {at_goal}");
        assert!(report.descending_fraction > 0.8, "{report:?}");
        // Stored without the sum-of-squares head: the file has no `v.sos_prior`.
        let mut file = llpm_nn::TensorFile::default();
        scalar.write_to(&mut file).unwrap();
        assert!(file.metadata("v.sos_prior").is_none());
        let mut file = llpm_nn::TensorFile::default();
        sos.write_to(&mut file).unwrap();
        assert!(file.metadata("v.sos_prior").is_some());
    }

    #[test]
    fn the_rate_per_second_changes_the_llpm_fit() {
        let data = contracting_dataset();
        let fit = |rate_per_second: bool| {
            let config = ProxyConfig {
                rate_per_second,
                c: 1.0,
                updates: 300,
                ..ProxyConfig::default()
            };
            let (model, report) = fit_proxy(task(&data), &config, 3).unwrap();
            let values = [[0.5f32, 0.1], [-0.3, 0.6], [0.9, -0.9]].map(|s| model.value(&s));
            (values, report.final_loss.rate)
        };
        let (per_step, per_step_rate) = fit(false);
        let (per_second, per_second_rate) = fit(true);
        assert_ne!(per_step, per_second);
        // Per second, c = 1 asks for a descent of 1 per second along every span: residuals
        // in V per second, not per step, so the rate term is of another size.
        assert!(
            per_step_rate != per_second_rate,
            "{per_step_rate} {per_second_rate}"
        );
    }

    #[test]
    fn std_floor_measures_tightly_held_features_in_units_of_the_floor() {
        // Feature 0 spreads with std 0.5, feature 1 with std 0.02.
        let obs: Vec<f32> = (0..40)
            .flat_map(|i| {
                let sign = if i % 2 == 0 { 1.0f32 } else { -1.0 };
                [0.5 * sign, 0.02 * sign]
            })
            .collect();
        let data = ExpertDataset::new(obs, 2, vec![40]).unwrap();
        let (mean, inv) = expert_normalizer(&data, 1e-3);
        assert!(mean.iter().all(|m| m.abs() < 1e-6), "{mean:?}");
        assert!(
            (inv[0] - 2.0).abs() < 1e-4 && (inv[1] - 50.0).abs() < 1e-2,
            "{inv:?}"
        );
        let (_, floored) = expert_normalizer(&data, 0.1);
        assert!((floored[0] - 2.0).abs() < 1e-4 && (floored[1] - 10.0).abs() < 1e-4);
        // The quadratic proxy weighs features by the same floored 1/std: with a floor above
        // both spreads it is isotropic, so a step along either feature costs the same.
        let contracting = contracting_dataset();
        let quadratic = |std_floor: f64| {
            let config = ProxyConfig {
                method: ProxyMethod::Quadratic,
                std_floor,
                ..ProxyConfig::default()
            };
            fit_proxy(task(&contracting), &config, 0).unwrap().0
        };
        let wide = quadratic(10.0);
        let (a, b) = (wide.value(&[0.3, 0.0]), wide.value(&[0.0, 0.3]));
        assert!(a > 0.0 && (a - b).abs() < 1e-6 * a, "{a} vs {b}");
        assert_ne!(quadratic(1e-3).value(&[0.3, 0.0]), a);
    }

    #[test]
    fn quadratic_is_scaled_to_one_at_the_starts() {
        let data = contracting_dataset();
        let config = ProxyConfig {
            method: ProxyMethod::Quadratic,
            ..ProxyConfig::default()
        };
        let (model, report) = fit_proxy(task(&data), &config, 0).unwrap();
        assert!((report.v_peak_median - 1.0).abs() < 1e-5);
        // The model itself is scaled: V is exactly quadratic, so its peak is the first state.
        let start = median_start_value(&model, &data);
        assert!((start - 1.0).abs() < 1e-5, "median V at the starts {start}");
        assert_eq!(model.value(&[0.0, 0.0]), 0.0);
        assert_eq!(report.descending_fraction, 1.0);
    }

    #[test]
    fn trajectories_much_longer_than_the_median_are_left_out_of_an_llpm_fit() {
        let plain = contracting_dataset();
        // The same five trajectories and a sixth that circles the goal for 100 steps.
        let mut obs = plain.observations().to_vec();
        for t in 0..100 {
            let a = t as f32 * 0.3;
            obs.extend_from_slice(&[0.8 * a.cos(), 0.8 * a.sin()]);
        }
        let looping = ExpertDataset::new(obs, 2, vec![30, 30, 30, 30, 30, 100]).unwrap();
        let config = |ratio: f32| ProxyConfig {
            updates: 200,
            max_length_ratio: ratio,
            ..ProxyConfig::default()
        };
        let (alone, alone_report) = fit_proxy(task(&plain), &config(0.0), 4).unwrap();
        let (cut, cut_report) = fit_proxy(task(&looping), &config(1.5), 4).unwrap();
        assert_eq!(cut_report.left_out, 1);
        assert_eq!(cut_report.transitions, alone_report.transitions);
        // Without the loop the fit is the one of the five alone, bit for bit.
        for x in [[0.3f32, -0.2], [0.9, 0.9], [-0.5, 0.1]] {
            assert_eq!(cut.value(&x), alone.value(&x), "{x:?}");
        }
        // Ratio 0, or a limit above the loop's length, keeps it.
        for ratio in [0.0, 4.0] {
            let (_, kept) = fit_proxy(task(&looping), &config(ratio), 4).unwrap();
            assert_eq!(
                (kept.left_out, kept.transitions),
                (0, 5 * 29 + 99),
                "{ratio}"
            );
        }
        let err = fit_proxy(task(&looping), &config(0.5), 4).unwrap_err();
        assert!(err.to_string().contains("max_length_ratio"), "{err}");
    }

    #[test]
    fn a_constant_landscape_is_reported_as_degenerate() {
        let report = FitReport {
            method: "llpm-paper",
            c: 1.0,
            scale: 1.0,
            updates: 10,
            final_loss: LossTermsReport::default(),
            transitions: 10,
            left_out: 0,
            settled_fraction: 0.0,
            v_goal: 99.0,
            v_min: 99.0,
            v_max: 99.00001,
            v_peak_median: 99.0,
            descending_fraction: 0.5,
            degenerate: None,
        };
        let err = check_degenerate(&report).unwrap_err().to_string();
        assert!(err.contains("constant on the expert states"), "{err}");
    }
}
