//! The tests of the proxy fit.

use super::*;
use crate::config::{FitGate, RateLoss, VForm};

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
    // The rate falls linearly from lr at the first update to lr/updates at the last.
    let lr = |u| super::budget::decayed_lr(1e-3, u, 200);
    assert_eq!(lr(0), 1e-3);
    assert!((lr(100) - 5e-4).abs() < 1e-9, "{}", lr(100));
    assert!((lr(199) - 5e-6).abs() < 1e-9, "{}", lr(199));
    assert!((1..200).all(|u| lr(u) < lr(u - 1)), "decreasing");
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
    let (per_step, _) = fit(false);
    let (per_second, _) = fit(true);
    assert_ne!(per_step, per_second);
    // The loss the fit uses: llpm's residual per expert step, `ΔV + c·k·Δt`, unless
    // `rate_per_second`, `c + ΔV/(k·Δt)`; llpm-paper per second always. The Huber threshold
    // is `rate_huber` steps' descent in the residual's units: `c·Δt` per step, `c` per second.
    let config = |rate_per_second| ProxyConfig {
        rate_per_second,
        rate_huber: 5.0,
        ..ProxyConfig::default()
    };
    let (c, dt) = (2.0, 0.1);
    let step = super::budget::loss_params(ProxyMethod::Llpm, &config(false), c, dt);
    let second = super::budget::loss_params(ProxyMethod::Llpm, &config(true), c, dt);
    let paper = super::budget::loss_params(ProxyMethod::LlpmPaper, &config(false), c, dt);
    assert!(step.per_step && !second.per_step && !paper.per_step);
    assert!((step.huber - 5.0 * c * dt).abs() < 1e-6, "{}", step.huber);
    assert!((second.huber - 5.0 * c).abs() < 1e-6, "{}", second.huber);
    assert_eq!(paper.huber, 0.0);
    // One 2-step span descending 0.3: per step r = −0.3 + 2·0.1·2 = 0.1; per second
    // r = 2 − 0.3/0.2 = 0.5, five times as large (1/(k·Δt)).
    let rate = |p: &crate::loss::LlpmLossParams| {
        let mut d = [0.0];
        crate::loss::llpm_loss(&[1.0], &[0.7], &[2.0], &[false], 0.0, p, &mut d)
            .0
            .rate
    };
    assert!(
        (rate(&step) - step.beta1 * 0.01).abs() < 1e-6,
        "{}",
        rate(&step)
    );
    assert!(
        (rate(&second) - second.beta1 * 0.25).abs() < 1e-6,
        "{}",
        rate(&second)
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

/// Trajectories of independent uniform states in [−1, 1]²: no V of the state descends along
/// more than about half of their transitions (a pair is as likely either way round), so every
/// learned fit of them fails the 60% check.
fn shuffled_dataset() -> ExpertDataset {
    use rand::{Rng, SeedableRng};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
    let obs: Vec<f32> = (0..5 * 30 * 2)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    ExpertDataset::new(obs, 2, vec![30; 5]).unwrap()
}

#[test]
fn the_gate_rejects_or_flags_a_degenerate_fit_as_configured() {
    let data = shuffled_dataset();
    let fit = |method: ProxyMethod, gate: FitGate| {
        let config = ProxyConfig {
            method,
            gate,
            updates: 300,
            ..ProxyConfig::default()
        };
        fit_proxy(task(&data), &config, 5)
    };
    let degenerate = |e: ProxyError| {
        let text = e.to_string();
        assert!(text.contains("fit is degenerate"), "{text}");
    };
    // Each method's own rule: llpm and lyap-risk refuse it, llpm-paper trains on it flagged.
    degenerate(fit(ProxyMethod::Llpm, FitGate::Method).unwrap_err());
    degenerate(fit(ProxyMethod::LyapRisk, FitGate::Method).unwrap_err());
    let (_, paper) = fit(ProxyMethod::LlpmPaper, FitGate::Method).unwrap();
    let reason = paper.degenerate.unwrap_or_default();
    assert!(reason.contains("fit is degenerate"), "{reason}");
    // `reject` refuses llpm-paper's too; `flag` returns every method's, flagged, with the
    // check's figures.
    degenerate(fit(ProxyMethod::LlpmPaper, FitGate::Reject).unwrap_err());
    for method in [
        ProxyMethod::Llpm,
        ProxyMethod::LyapRisk,
        ProxyMethod::LlpmPaper,
    ] {
        let (model, report) = fit(method, FitGate::Flag).unwrap();
        assert!(report.degenerate.is_some(), "{method:?}: {report:?}");
        assert!(report.descending_fraction < 0.6, "{report:?}");
        assert!(model.value(&[0.5, 0.5]).is_finite());
    }
    // A fit that passes is never flagged.
    let contracting = contracting_dataset();
    let config = ProxyConfig {
        gate: FitGate::Flag,
        updates: 1500,
        ..ProxyConfig::default()
    };
    let (_, report) = fit_proxy(task(&contracting), &config, 7).unwrap();
    assert_eq!(report.degenerate, None);
}

#[test]
fn the_paper_loss_and_lyapunov_risk_take_llpms_sum_of_squares_form() {
    let data = contracting_dataset();
    let fit = |method: ProxyMethod, baseline_form: VForm| {
        let config = ProxyConfig {
            method,
            baseline_form,
            updates: 1500,
            ..ProxyConfig::default()
        };
        fit_proxy(task(&data), &config, 7).unwrap()
    };
    for method in [ProxyMethod::LlpmPaper, ProxyMethod::LyapRisk] {
        let (scalar, _) = fit(method, VForm::Scalar);
        let (sos, report) = fit(method, VForm::SumOfSquares);
        // Zero at the goal and never negative by construction, stored with its head.
        assert_eq!(sos.value(&[0.0, 0.0]), 0.0, "{method:?}");
        assert!(scalar.value(&[0.0, 0.0]) != 0.0, "{method:?}");
        assert!(sos.value(&[-3.0, 2.0]) > 0.0);
        assert_eq!(sos.method(), method);
        let mut file = llpm_nn::TensorFile::default();
        sos.write_to(&mut file).unwrap();
        assert!(file.metadata("v.sos_prior").is_some(), "{method:?}");
        let mut file = llpm_nn::TensorFile::default();
        scalar.write_to(&mut file).unwrap();
        assert!(file.metadata("v.sos_prior").is_none(), "{method:?}");
        assert!(report.descending_fraction > 0.6, "{method:?}: {report:?}");
    }
    // `baseline_form` is not llpm's: llpm keeps `form`.
    let (llpm, _) = fit(ProxyMethod::Llpm, VForm::Scalar);
    assert_eq!(llpm.value(&[0.0, 0.0]), 0.0);
}

#[test]
fn the_hinge_rate_loss_changes_the_llpm_fit_and_still_descends() {
    let data = contracting_dataset();
    let fit = |rate_loss: RateLoss| {
        let config = ProxyConfig {
            rate_loss,
            updates: 1500,
            ..ProxyConfig::default()
        };
        fit_proxy(task(&data), &config, 7).unwrap()
    };
    let (squared, _) = fit(RateLoss::Squared);
    let (hinge, report) = fit(RateLoss::Hinge);
    assert_ne!(squared, hinge);
    assert!(report.descending_fraction > 0.9, "{report:?}");
    assert!(hinge.value(&[0.8, 0.0]) > hinge.value(&[0.2, 0.0]));
}
