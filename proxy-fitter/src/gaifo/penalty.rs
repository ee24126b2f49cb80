//! The discriminator's gradient penalty (R1, Mescheder et al. 2018, "Which training methods
//! for GANs do actually converge?"): `P = (γ/2)·mean_j ‖∇_x z(x_j)‖²` over the expert half of
//! a batch, `z` the logit and `x` the normalised `(s, s')`. It keeps the discriminator flat
//! on the expert data, so that its reward does not turn into a cliff at the data's edge.
//!
//! Its parameter gradient is `γ·mean_j J_θ(g_j)ᵀ g_j` with `g_j = ∇_x z(x_j)`, the directional
//! derivative of `∇_θ z` along `g_j`; llpm's MLP has no second-order backward, so that is taken
//! by a central difference of two parameter gradients, at `x_j ± h·g_j/‖g_j‖` with
//! `h = PENALTY_STEP` (error `O(h²)`; the test checks it against a finite difference of `P`).

use llpm_nn::{Mlp, MlpScratch};

use super::Discriminator;

/// Step `h` of the central difference, in normalised input units.
pub const PENALTY_STEP: f32 = 1e-2;

/// Buffers of the gradient penalty, sized for `rows` expert rows of `width` inputs.
#[derive(Debug, Clone, Default)]
pub(crate) struct PenaltyScratch {
    ones: Vec<f32>,
    dx: Vec<f32>,
    x: Vec<f32>,
    dz: Vec<f32>,
}

impl PenaltyScratch {
    /// Buffers for up to `rows` rows of `width` inputs.
    pub(crate) fn new(rows: usize, width: usize) -> Self {
        Self {
            ones: vec![1.0; rows],
            dx: vec![0.0; rows * width],
            x: vec![0.0; 2 * rows * width],
            dz: vec![0.0; 2 * rows],
        }
    }
}

/// The input gradients `∇_x z` of the rows of `x` (each of `net.input_dim()` inputs) into
/// `ps.dx`; returns `P = (γ/2)·mean ‖∇_x z‖²`.
fn input_gradients(
    net: &Mlp,
    x: &[f32],
    gamma: f32,
    mlp: &mut MlpScratch,
    ps: &mut PenaltyScratch,
) -> f32 {
    let w = net.input_dim();
    let rows = x.len() / w;
    net.forward(x, rows, mlp);
    let dx = &mut ps.dx[..rows * w];
    net.input_gradient(x, &ps.ones[..rows], mlp, dx);
    let sum: f32 = dx.iter().map(|g| g * g).sum();
    0.5 * gamma * sum / rows as f32
}

/// Adds `∇_θ P` for the rows of `x` to `grad` (central difference along each row's input
/// gradient) and returns `P`. No allocation.
pub(crate) fn add_penalty_gradient(
    net: &Mlp,
    x: &[f32],
    gamma: f32,
    mlp: &mut MlpScratch,
    ps: &mut PenaltyScratch,
    grad: &mut [f32],
) -> f32 {
    let w = net.input_dim();
    let rows = x.len() / w;
    let penalty = input_gradients(net, x, gamma, mlp, ps);
    let h = PENALTY_STEP;
    let (plus, minus) = ps.x[..2 * rows * w].split_at_mut(rows * w);
    let (dz_plus, dz_minus) = ps.dz[..2 * rows].split_at_mut(rows);
    for j in 0..rows {
        let g = &ps.dx[j * w..][..w];
        let norm = g.iter().map(|v| v * v).sum::<f32>().sqrt();
        let row = &x[j * w..][..w];
        let scale = if norm > 0.0 { h / norm } else { 0.0 };
        for i in 0..w {
            plus[j * w + i] = row[i] + scale * g[i];
            minus[j * w + i] = row[i] - scale * g[i];
        }
        // γ/rows · ‖g‖ · (∇_θ z(x + h·u) − ∇_θ z(x − h·u)) / (2h)
        let coef = gamma * norm / (2.0 * h * rows as f32);
        dz_plus[j] = coef;
        dz_minus[j] = -coef;
    }
    let xp = &ps.x[..2 * rows * w];
    net.forward(xp, 2 * rows, mlp);
    net.backward(xp, &ps.dz[..2 * rows], mlp, grad, None);
    penalty
}

impl Discriminator {
    /// Adds the gradient penalty's parameter gradient on the expert half (the first `rows`
    /// rows of the batch inputs) to the update's gradient; returns the penalty.
    pub(super) fn add_grad_penalty(&mut self, rows: usize) -> f32 {
        let expert = &self.x[..rows * self.reward.net.input_dim()];
        add_penalty_gradient(
            &self.reward.net,
            expert,
            self.config.grad_penalty,
            &mut self.scratch,
            &mut self.penalty,
            &mut self.grad,
        )
    }
}

#[cfg(test)]
mod tests {
    use llpm_nn::{Activation, Init};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::super::tests::contracting_expert_drifting_learner;
    use super::*;
    use crate::GaifoConfig;

    #[test]
    fn the_penalty_gradient_matches_a_finite_difference_of_the_penalty() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (rows, w, gamma) = (5, 4, 3.0);
        let mut net = Mlp::with_init(
            &[w, 8, 8, 1],
            &[Activation::Tanh, Activation::Tanh, Activation::Identity],
            Init::XavierUniform { gain: 1.5 },
            &mut rng,
        );
        let x: Vec<f32> = (0..rows * w).map(|_| rng.random_range(-1.5..1.5)).collect();
        let mut mlp = net.scratch(2 * rows);
        let mut ps = PenaltyScratch::new(rows, w);
        let mut grad = vec![0.0; net.num_params()];
        let p0 = add_penalty_gradient(&net, &x, gamma, &mut mlp, &mut ps, &mut grad);
        assert!(p0 > 0.0);
        let params = net.params().to_vec();
        let mut value = |net: &Mlp| input_gradients(net, &x, gamma, &mut mlp, &mut ps);
        let mut worst = 0.0f32;
        let scale = grad.iter().fold(0.0f32, |m, g| m.max(g.abs()));
        for i in (0..params.len()).step_by(7) {
            let eps = 1e-2;
            let mut p = params.clone();
            p[i] += eps;
            net.set_params(&p);
            let up = value(&net);
            p[i] -= 2.0 * eps;
            net.set_params(&p);
            let down = value(&net);
            let fd = (up - down) / (2.0 * eps);
            worst = worst.max((fd - grad[i]).abs());
        }
        assert!(scale > 0.1, "gradient too small to test: {scale}");
        assert!(
            worst < 2e-2 * scale,
            "worst error {worst}, largest gradient {scale}"
        );
    }

    #[test]
    fn the_penalty_flattens_the_discriminator_on_the_expert_data() {
        let (data, learner_s, learner_next) = contracting_expert_drifting_learner();
        let sharpness = |grad_penalty: f32| {
            let config = GaifoConfig {
                updates_per_iteration: 300,
                batch_size: 64,
                grad_penalty,
                ..GaifoConfig::default()
            };
            let mut disc = Discriminator::new(&data, config, 1);
            let stats = disc.update(&learner_s, &learner_next);
            assert_eq!(stats.grad_penalty > 0.0, grad_penalty > 0.0);
            // Mean ‖∇_x z‖² over the expert transitions.
            let (es, en) = data.transitions();
            let n = es.len() / 2;
            let reward = disc.reward();
            let mut x = vec![0.0; n * 4];
            reward.inputs_into(&es, &en, &mut x);
            let mut mlp = reward.net.scratch(n);
            let mut ps = PenaltyScratch::new(n, 4);
            2.0 * input_gradients(&reward.net, &x, 1.0, &mut mlp, &mut ps)
        };
        let (plain, penalised) = (sharpness(0.0), sharpness(10.0));
        assert!(
            penalised < 0.25 * plain,
            "mean ‖∇z‖² on expert data: {penalised} with the penalty, {plain} without"
        );
    }
}
