//! The proxy-fitting losses on a minibatch of V values, with their gradients with respect to
//! those values (the caller backpropagates them through the network).

/// Parameters of the LLPM loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LlpmLossParams {
    /// Descent rate `c` (V units per second).
    pub c: f32,
    /// Weight `β1` of the rate term.
    pub beta1: f32,
    /// Control period `Δt` in seconds.
    pub dt_s: f32,
    /// `true` (llpm): the rate residual in V units per expert step, `ΔV + c·Δt`;
    /// `false` (llpm-paper): per second, `c + ΔV/Δt`, as the paper writes it.
    pub per_step: bool,
    /// Residuals larger than this count linearly (Huber: `2δ|r| − δ²` instead of `r²`), so
    /// that a few demonstrations whose spans contradict the rest (an expert that loops) do
    /// not dominate the fit; 0: squared everywhere.
    pub huber: f32,
    /// Weight of the anchor term on settled samples (1 in the llpm default).
    pub anchor: f32,
    /// The one-sided rate term `max(0, r)` instead of `r²` (`proxy.rate_loss = "hinge"`):
    /// descending faster than `c` costs nothing; `huber` does not apply.
    pub hinge: bool,
}

/// The loss and its terms, each already weighted, for a fit report.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LossTerms {
    /// `V(s*)²`.
    pub goal: f32,
    /// `mean max(0, −V(s))`.
    pub positivity: f32,
    /// The rate (LLPM) or descent (Lyapunov risk) term.
    pub rate: f32,
    /// `mean V(s)²` over settled transitions (LLPM only).
    pub anchor: f32,
    /// Sum of the terms.
    pub total: f32,
}

impl LossTerms {
    /// Adds `other` scaled by `w` (for running averages).
    pub fn add_scaled(&mut self, other: &LossTerms, w: f32) {
        self.goal += w * other.goal;
        self.positivity += w * other.positivity;
        self.rate += w * other.rate;
        self.anchor += w * other.anchor;
        self.total += w * other.total;
    }
}

/// LLPM loss over `B` samples `(s, s')`, `s'` being `k_b` expert steps after `s`:
/// `V(s*)² + mean max(0, −V(s)) + β1·(1/B)·Σ_moving r² + (1/B)·Σ_settled V(s)²`, where the
/// rate residual `r` is `c + (V(s') − V(s))/(k·Δt)` (paper, with `k = 1`) or
/// `V(s') − V(s) + c·k·Δt` (per step). `V(s')` is a constant (stopped gradient).
/// `settled[b]` replaces sample `b`'s rate term with the anchor `V(s)²`; pass all `false`
/// (and all `k = 1`, `huber = 0`) for the paper's loss. With `huber = δ > 0`, `r²` becomes
/// `2δ|r| − δ²` where `|r| > δ`; with `hinge`, `r²` becomes `max(0, r)` (its gradient 1
/// where `r > 0`, else 0).
///
/// Writes `∂L/∂V(s_b)` into `d_v_s` and returns the terms and `∂L/∂V(s*)`.
///
/// # Panics
/// If the slices have different lengths or are empty.
pub fn llpm_loss(
    v_s: &[f32],
    v_next: &[f32],
    steps: &[f32],
    settled: &[bool],
    v_goal: f32,
    p: &LlpmLossParams,
    d_v_s: &mut [f32],
) -> (LossTerms, f32) {
    let b = v_s.len();
    assert!(b > 0, "empty minibatch");
    assert!(v_next.len() == b && steps.len() == b && settled.len() == b && d_v_s.len() == b);
    let inv_b = 1.0 / b as f32;
    let mut terms = LossTerms {
        goal: v_goal * v_goal,
        ..LossTerms::default()
    };
    for i in 0..b {
        let mut d = 0.0;
        if v_s[i] < 0.0 {
            terms.positivity -= v_s[i] * inv_b;
            d -= inv_b;
        }
        if settled[i] {
            terms.anchor += p.anchor * v_s[i] * v_s[i] * inv_b;
            d += p.anchor * 2.0 * v_s[i] * inv_b;
        } else {
            let delta = v_next[i] - v_s[i];
            let span_s = steps[i] * p.dt_s;
            let (r, dr_dv) = if p.per_step {
                (delta + p.c * span_s, -1.0)
            } else {
                (p.c + delta / span_s, -1.0 / span_s)
            };
            // r² or, past the Huber threshold, its tangent continuation 2δ|r| − δ²; or the
            // hinge max(0, r).
            let (loss, dloss_dr) = if p.hinge {
                if r > 0.0 {
                    (r, 1.0)
                } else {
                    (0.0, 0.0)
                }
            } else if p.huber > 0.0 && r.abs() > p.huber {
                (
                    2.0 * p.huber * r.abs() - p.huber * p.huber,
                    2.0 * p.huber * r.signum(),
                )
            } else {
                (r * r, 2.0 * r)
            };
            terms.rate += p.beta1 * loss * inv_b;
            d += p.beta1 * dloss_dr * dr_dv * inv_b;
        }
        d_v_s[i] = d;
    }
    terms.total = terms.goal + terms.positivity + terms.rate + terms.anchor;
    (terms, 2.0 * v_goal)
}

/// Lyapunov risk (Neural Lyapunov Control) over `B` transitions:
/// `mean(max(0, −V(s)) + max(0, L_fV(s) + margin)) + V(s*)²` with
/// `L_fV = (V(s') − V(s))/Δt`; gradients flow through both `V(s)` and `V(s')`. `margin = 0`
/// is the formula as published; NLC's code uses a positive margin so that V = 0 is not a
/// minimiser.
///
/// Writes `∂L/∂V(s_b)` and `∂L/∂V(s'_b)`; returns the terms and `∂L/∂V(s*)`.
///
/// # Panics
/// If the slices have different lengths or are empty.
pub fn lyap_risk_loss(
    v_s: &[f32],
    v_next: &[f32],
    v_goal: f32,
    dt_s: f32,
    margin: f32,
    d_v_s: &mut [f32],
    d_v_next: &mut [f32],
) -> (LossTerms, f32) {
    let b = v_s.len();
    assert!(b > 0, "empty minibatch");
    assert!(v_next.len() == b && d_v_s.len() == b && d_v_next.len() == b);
    let inv_b = 1.0 / b as f32;
    let mut terms = LossTerms {
        goal: v_goal * v_goal,
        ..LossTerms::default()
    };
    for i in 0..b {
        let (mut ds, mut dn) = (0.0, 0.0);
        if v_s[i] < 0.0 {
            terms.positivity -= v_s[i] * inv_b;
            ds -= inv_b;
        }
        let lie = (v_next[i] - v_s[i]) / dt_s + margin;
        if lie > 0.0 {
            terms.rate += lie * inv_b;
            ds -= inv_b / dt_s;
            dn += inv_b / dt_s;
        }
        d_v_s[i] = ds;
        d_v_next[i] = dn;
    }
    terms.total = terms.goal + terms.positivity + terms.rate;
    (terms, 2.0 * v_goal)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn llpm_paper_loss_matches_hand_computed_values() {
        // Two transitions, Δt = 0.5, c = 2, β1 = 0.1, V(s*) = 0.3.
        let p = LlpmLossParams {
            c: 2.0,
            beta1: 0.1,
            dt_s: 0.5,
            per_step: false,
            anchor: 1.0,
            huber: 0.0,
            hinge: false,
        };
        let v_s = [1.0, -0.5];
        let v_next = [0.5, -0.25];
        let mut d = [0.0; 2];
        let (t, d_goal) = llpm_loss(&v_s, &v_next, &[1.0; 2], &[false, false], 0.3, &p, &mut d);
        // r0 = 2 + (0.5 − 1)/0.5 = 1; r1 = 2 + 0.25/0.5 = 2.5
        // rate = 0.1·(1 + 6.25)/2 = 0.3625; positivity = 0.5/2 = 0.25; goal = 0.09
        assert!((t.rate - 0.3625).abs() < 1e-6, "{t:?}");
        assert!((t.positivity - 0.25).abs() < 1e-6);
        assert!((t.goal - 0.09).abs() < 1e-6);
        assert!((t.total - 0.7025).abs() < 1e-6);
        // ∂/∂v0 = 0.1·2·1·(−2)/2 = −0.2; ∂/∂v1 = −1/2 + 0.1·2·2.5·(−2)/2 = −1
        assert!(
            (d[0] + 0.2).abs() < 1e-6 && (d[1] + 1.0).abs() < 1e-6,
            "{d:?}"
        );
        assert!((d_goal - 0.6).abs() < 1e-6);
    }

    #[test]
    fn llpm_per_step_loss_anchors_settled_transitions() {
        let p = LlpmLossParams {
            c: 0.5,
            beta1: 2.0,
            dt_s: 0.2,
            per_step: true,
            anchor: 1.0,
            huber: 0.0,
            hinge: false,
        };
        let v_s = [0.4, 0.1];
        let v_next = [0.2, 0.1];
        let mut d = [0.0; 2];
        let (t, _) = llpm_loss(&v_s, &v_next, &[1.0, 0.0], &[false, true], 0.0, &p, &mut d);
        // r0 = −0.2 + 0.1 = −0.1: rate = 2·0.01/2 = 0.01; anchor = 0.01/2 = 0.005
        assert!(
            (t.rate - 0.01).abs() < 1e-7 && (t.anchor - 0.005).abs() < 1e-7,
            "{t:?}"
        );
        // ∂/∂v0 = 2·2·(−0.1)·(−1)/2 = 0.2; ∂/∂v1 = 2·0.1/2 = 0.1
        assert!(
            (d[0] - 0.2).abs() < 1e-6 && (d[1] - 0.1).abs() < 1e-6,
            "{d:?}"
        );
        // `anchor_weight` scales the anchor and its gradient only.
        let light = LlpmLossParams { anchor: 0.25, ..p };
        let (t, _) = llpm_loss(
            &v_s,
            &v_next,
            &[1.0, 0.0],
            &[false, true],
            0.0,
            &light,
            &mut d,
        );
        assert!(
            (t.rate - 0.01).abs() < 1e-7 && (t.anchor - 0.00125).abs() < 1e-8,
            "{t:?}"
        );
        assert!(
            (d[0] - 0.2).abs() < 1e-6 && (d[1] - 0.025).abs() < 1e-6,
            "{d:?}"
        );
    }

    #[test]
    fn huber_counts_large_residuals_linearly() {
        let p = LlpmLossParams {
            c: 1.0,
            beta1: 1.0,
            dt_s: 0.1,
            per_step: true,
            anchor: 1.0,
            huber: 0.1,
            hinge: false,
        };
        let mut d = [0.0; 2];
        // r = 0.9 − 1.0 + 0.1 = 0 and r = 1.3 − 1.0 + 0.1 = 0.4 (> δ = 0.1):
        // rate = (0 + 2·0.1·0.4 − 0.01)/2 = 0.035; ∂/∂v1 = 2·0.1·(−1)/2 = −0.1.
        let (t, _) = llpm_loss(
            &[1.0, 1.0],
            &[0.9, 1.3],
            &[1.0; 2],
            &[false; 2],
            0.0,
            &p,
            &mut d,
        );
        assert!((t.rate - 0.035).abs() < 1e-6, "{t:?}");
        assert!(d[0].abs() < 1e-6 && (d[1] + 0.1).abs() < 1e-6, "{d:?}");
        // Inside the threshold it is the squared loss: r = 0.05.
        let (t, _) = llpm_loss(&[1.0], &[0.95], &[1.0], &[false], 0.0, &p, &mut d[..1]);
        assert!((t.rate - 0.0025).abs() < 1e-7, "{t:?}");
    }

    #[test]
    fn a_k_step_span_descends_k_times_as_far() {
        let p = LlpmLossParams {
            c: 1.0,
            beta1: 1.0,
            dt_s: 0.1,
            per_step: true,
            anchor: 1.0,
            huber: 0.0,
            hinge: false,
        };
        let mut d = [0.0];
        // V falls by 0.3 over 3 steps of 0.1 s at rate 1: no residual.
        let (t, _) = llpm_loss(&[1.0], &[0.7], &[3.0], &[false], 0.0, &p, &mut d);
        assert!(t.rate.abs() < 1e-10 && d[0].abs() < 1e-6, "{t:?}");
        // Falling by only 0.1 over those 3 steps leaves r = 0.2.
        let (t, _) = llpm_loss(&[1.0], &[0.9], &[3.0], &[false], 0.0, &p, &mut d);
        assert!((t.rate - 0.04).abs() < 1e-6, "{t:?}");
    }

    #[test]
    fn lyap_risk_matches_hand_computed_values_and_flows_into_both_states() {
        let v_s = [1.0, 0.5];
        let v_next = [1.2, 0.3];
        let (mut ds, mut dn) = ([0.0; 2], [0.0; 2]);
        let (t, _) = lyap_risk_loss(&v_s, &v_next, 0.1, 0.1, 0.0, &mut ds, &mut dn);
        // L_fV = 2 (ascends) and −2 (descends): rate = 2/2 = 1
        assert!((t.rate - 1.0).abs() < 1e-5 && t.positivity == 0.0);
        assert!((t.total - 1.01).abs() < 1e-5);
        assert!((ds[0] + 5.0).abs() < 1e-5 && (dn[0] - 5.0).abs() < 1e-5);
        assert_eq!((ds[1], dn[1]), (0.0, 0.0));
    }

    /// The LLPM loss from its doc formula in f64, of `x = [V(s_0) .. V(s_B−1), V(s*)]`.
    fn llpm_reference(
        x: &[f64],
        v_next: &[f32],
        steps: &[f32],
        settled: &[bool],
        p: &LlpmLossParams,
    ) -> f64 {
        let b = v_next.len();
        let mut total = x[b] * x[b];
        for i in 0..b {
            let v = x[i];
            total += (-v).max(0.0) / b as f64;
            if settled[i] {
                total += p.anchor as f64 * v * v / b as f64;
            } else {
                let span_s = steps[i] as f64 * p.dt_s as f64;
                let (c, delta) = (p.c as f64, v_next[i] as f64 - v);
                let r = if p.per_step {
                    delta + c * span_s
                } else {
                    c + delta / span_s
                };
                let h = p.huber as f64;
                let loss = if p.hinge {
                    r.max(0.0)
                } else if h > 0.0 && r.abs() > h {
                    2.0 * h * r.abs() - h * h
                } else {
                    r * r
                };
                total += p.beta1 as f64 * loss / b as f64;
            }
        }
        total
    }

    /// Lyapunov risk from its doc formula in f64, of
    /// `x = [V(s_0) .. V(s_B−1), V(s'_0) .. V(s'_B−1), V(s*)]`.
    fn lyap_risk_reference(x: &[f64], dt_s: f64, margin: f64) -> f64 {
        let b = (x.len() - 1) / 2;
        let mut total = x[2 * b] * x[2 * b];
        for i in 0..b {
            let lie = (x[b + i] - x[i]) / dt_s + margin;
            total += ((-x[i]).max(0.0) + lie.max(0.0)) / b as f64;
        }
        total
    }

    /// Central difference of `f` along `x[k]` in f64.
    fn central_difference(f: impl Fn(&[f64]) -> f64, x: &[f64], k: usize) -> f64 {
        let h = 1e-6;
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[k] += h;
        minus[k] -= h;
        (f(&plus) - f(&minus)) / (2.0 * h)
    }

    fn close(got: f32, want: f64) -> bool {
        (got as f64 - want).abs() <= 1e-5 + 1e-4 * want.abs()
    }

    #[test]
    fn llpm_gradients_match_f64_finite_differences() {
        // Every branch: a negative V (positivity), a settled sample (anchor), a 3-step span,
        // each V at least 0.1 from the kink at 0; and the goal term.
        let v_s = [0.3f32, -0.2, 0.9, -0.4];
        let v_next = [0.1f32, 0.0, 1.0, -0.1];
        let settled = [false, true, false, false];
        let steps = [1.0, 1.0, 3.0, 2.0];
        let v_goal = 0.2f32;
        // Per-step residuals −0.05, 0.55, 0.6: with huber 0.2 one quadratic, two linear.
        for (per_step, huber) in [(false, 0.0), (true, 0.0), (true, 0.2)] {
            let p = LlpmLossParams {
                c: 1.5,
                beta1: 0.7,
                dt_s: 0.1,
                per_step,
                huber,
                anchor: 0.5,
                hinge: false,
            };
            let mut d = [0.0; 4];
            let (t, d_goal) = llpm_loss(&v_s, &v_next, &steps, &settled, v_goal, &p, &mut d);
            let x: Vec<f64> = v_s.iter().chain([&v_goal]).map(|&v| v as f64).collect();
            let f = |x: &[f64]| llpm_reference(x, &v_next, &steps, &settled, &p);
            assert!(close(t.total, f(&x)), "per_step {per_step}: {t:?}");
            for (k, &g) in d.iter().chain([&d_goal]).enumerate() {
                let fd = central_difference(f, &x, k);
                assert!(
                    fd.abs() > 1e-2,
                    "per_step {per_step}: input {k} has no gradient"
                );
                assert!(
                    close(g, fd),
                    "per_step {per_step} input {k}: got {g} fd {fd}"
                );
            }
        }
    }

    #[test]
    fn the_hinge_rate_term_counts_only_too_slow_descents() {
        // Per step, c·Δt = 0.1: r = ΔV + 0.1. Sample 0 descends by 0.3 (r = −0.2: faster than
        // c, free), sample 1 by 0.05 (r = 0.05), sample 2 ascends by 0.2 (r = 0.3).
        let p = LlpmLossParams {
            c: 1.0,
            beta1: 2.0,
            dt_s: 0.1,
            per_step: true,
            anchor: 1.0,
            huber: 0.1, // does not apply to the hinge
            hinge: true,
        };
        let mut d = [0.0; 3];
        let (t, _) = llpm_loss(
            &[1.0, 1.0, 1.0],
            &[0.7, 0.95, 1.2],
            &[1.0; 3],
            &[false; 3],
            0.0,
            &p,
            &mut d,
        );
        // rate = 2·(0 + 0.05 + 0.3)/3; ∂/∂V(s) = β1·(∂r/∂V(s) = −1)/B where r > 0.
        assert!((t.rate - 0.7 / 3.0).abs() < 1e-6, "{t:?}");
        assert_eq!(d[0], 0.0);
        assert!(
            (d[1] + 2.0 / 3.0).abs() < 1e-6 && (d[2] + 2.0 / 3.0).abs() < 1e-6,
            "{d:?}"
        );
    }

    #[test]
    fn hinge_gradients_match_f64_finite_differences() {
        // Residuals on both sides of the hinge, each at least 0.15 from its kink, per step and
        // per second (c = 1.5, Δt = 0.1); a settled sample and a negative V for the other
        // terms; and the goal term.
        let v_s = [0.3f32, -0.2, 0.9, -0.4, 0.5];
        let v_next = [0.0f32, 0.0, 1.0, -0.1, 0.2];
        let settled = [false, true, false, false, false];
        let steps = [1.0, 1.0, 3.0, 2.0, 1.0];
        let v_goal = 0.2f32;
        // Per step: r = −0.15, (settled), 0.55, 0.6, −0.15. Per second (k·Δt = 0.1, 0.3, 0.2,
        // 0.1): r = −1.5, (settled), 1.83, 3.0, −1.5.
        for per_step in [true, false] {
            let p = LlpmLossParams {
                c: 1.5,
                beta1: 0.7,
                dt_s: 0.1,
                per_step,
                huber: 0.0,
                anchor: 0.5,
                hinge: true,
            };
            let mut d = [0.0; 5];
            let (t, d_goal) = llpm_loss(&v_s, &v_next, &steps, &settled, v_goal, &p, &mut d);
            let x: Vec<f64> = v_s.iter().chain([&v_goal]).map(|&v| v as f64).collect();
            let f = |x: &[f64]| llpm_reference(x, &v_next, &steps, &settled, &p);
            assert!(close(t.total, f(&x)), "per_step {per_step}: {t:?}");
            assert!(t.rate > 0.0, "{t:?}");
            let mut zero = 0;
            for (k, &g) in d.iter().chain([&d_goal]).enumerate() {
                let fd = central_difference(f, &x, k);
                zero += usize::from(fd == 0.0);
                assert!(
                    close(g, fd),
                    "per_step {per_step} input {k}: got {g} fd {fd}"
                );
            }
            // Samples 0 and 4 descend faster than c and are positive: no gradient at all.
            assert_eq!((d[0], d[4], zero), (0.0, 0.0, 2), "{d:?}");
        }
    }

    #[test]
    fn lyap_risk_gradients_match_f64_finite_differences() {
        // Lie derivatives (with the margin) 2.1, −1.9, 2.1, −0.9: ascending and descending, none
        // near the kink; negative V ascending (2) and descending (3); and the goal term.
        let v_s = [1.0f32, 0.5, -0.3, -0.2];
        let v_next = [1.2f32, 0.3, -0.1, -0.3];
        let (v_goal, dt_s, margin) = (-0.25f32, 0.1f32, 0.1f32);
        let (mut ds, mut dn) = ([0.0; 4], [0.0; 4]);
        let (t, d_goal) = lyap_risk_loss(&v_s, &v_next, v_goal, dt_s, margin, &mut ds, &mut dn);
        let x: Vec<f64> = v_s
            .iter()
            .chain(&v_next)
            .chain([&v_goal])
            .map(|&v| v as f64)
            .collect();
        let f = |x: &[f64]| lyap_risk_reference(x, dt_s as f64, margin as f64);
        assert!(close(t.total, f(&x)), "{t:?}");
        let mut nonzero = 0;
        for (k, &g) in ds.iter().chain(&dn).chain([&d_goal]).enumerate() {
            let fd = central_difference(f, &x, k);
            nonzero += usize::from(fd.abs() > 1e-2);
            assert!(close(g, fd), "input {k}: got {g} fd {fd}");
        }
        // V(s_0), V(s'_0), V(s_2), V(s'_2) (ascending), V(s_3) (negative) and V(s*); not sample
        // 1 (descending, positive) nor V(s'_3).
        assert_eq!(nonzero, 6);
    }
}
