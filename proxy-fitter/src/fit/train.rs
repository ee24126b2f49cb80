//! The minibatch loop of a learned proxy: each update samples `batch_size` spans of expert
//! states (and the goal), evaluates V on them, takes the loss's gradient through the network
//! (and the sum-of-squares head), clips it and steps Adam.

use llpm_nn::{clip_grad_norm, Activation, Adam, AdamConfig, Init, Mlp};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::budget::{decayed_lr, loss_params, report_tail_start};
use crate::config::{ProxyConfig, ProxyMethod, VForm};
use crate::dataset::ExpertDataset;
use crate::loss::{llpm_loss, lyap_risk_loss, LossTerms};
use crate::model::{sos_raw, ProxyModel};
use crate::spans::Spans;

/// What the loop learns from: the fit's data, its spans and the budget derived from them.
pub(super) struct TrainData<'a> {
    /// The expert data (without the trajectories left out).
    pub data: &'a ExpertDataset,
    /// The equilibrium observation `s*`.
    pub goal: &'a [f32],
    /// The spans the loss samples.
    pub spans: &'a Spans,
    /// How many steps ahead a span may look (0: to its end).
    pub horizon: usize,
    /// Minibatch updates to run.
    pub updates: usize,
    /// The descent rate.
    pub c: f32,
    /// The control period (s).
    pub dt: f32,
}

/// Trains the network of `method` (not `quadratic`) from `seed` on `t` with inputs normalised
/// by `mean` and `inv_std`; returns the model (unscaled) and the loss terms averaged over the
/// last tenth of the updates.
pub(super) fn train(
    method: ProxyMethod,
    config: &ProxyConfig,
    t: &TrainData<'_>,
    mean: Vec<f32>,
    inv_std: Vec<f32>,
    seed: u64,
) -> (ProxyModel, LossTerms) {
    let TrainData {
        data,
        goal,
        spans: fit_spans,
        horizon,
        updates,
        c,
        dt,
    } = *t;
    let d = data.obs_dim();
    let obs = data.observations();
    let row = |r: usize| &obs[r * d..(r + 1) * d];
    let mut report_terms = LossTerms::default();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // The sum-of-squares form with m outputs (llpm unless `form = "scalar"`, llpm-paper and
    // lyap-risk with `baseline_form = "sum-of-squares"`), else one scalar output.
    let m = if config.form_of(method) == VForm::SumOfSquares {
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
    let mut net = Mlp::with_init(&sizes, &acts, Init::XavierUniform { gain: 1.0 }, &mut rng);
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
    let params = loss_params(method, config, c, dt);
    let shell = ProxyModel::mlp(
        method,
        goal.to_vec(),
        mean.clone(),
        inv_std.clone(),
        net.clone(),
        prior,
    );
    let tail_start = report_tail_start(updates);
    for update in 0..updates {
        for j in 0..b {
            let (now, later, k, settled) = fit_spans.sample(&mut rng, horizon);
            raw[j * d..][..d].copy_from_slice(row(now));
            raw[(b + j) * d..][..d].copy_from_slice(row(later));
            mask[j] = settled;
            steps[j] = k as f32;
        }
        raw[2 * b * d..].copy_from_slice(goal);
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
            adam.set_lr(decayed_lr(config.lr, update, updates));
        }
        adam.step(net.params_mut(), &grad);
        if update >= tail_start {
            report_terms.add_scaled(&terms, 1.0 / (updates - tail_start) as f32);
        }
    }
    let model = ProxyModel::mlp(method, goal.to_vec(), mean, inv_std, net, prior);
    (model, report_terms)
}
