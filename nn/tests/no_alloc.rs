//! The hot paths allocate nothing once their buffers exist: forward, backward, input
//! gradient, the policy heads, Adam, clipping and normalisation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use llpm_nn::{
    clip_grad_norm, Activation, Adam, AdamConfig, Categorical, DiagGaussian, Init, Mlp, RunningNorm,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Counts allocations made by any thread of this test binary (it holds one test only).
struct CountingAlloc;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: CountingAlloc = CountingAlloc;

#[test]
fn training_and_acting_steps_allocate_nothing() {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let acts = [Activation::Tanh, Activation::Relu, Activation::Identity];
    let mut mlp = Mlp::with_init(
        &[11, 64, 64, 3],
        &acts,
        Init::Orthogonal { gain: 1.0 },
        &mut rng,
    );
    let batch = 32;
    let mut scratch = mlp.scratch(64);
    let x = vec![0.25f32; batch * 11];
    let mut mean = vec![0.0f32; batch * 3];
    let log_std = vec![-0.5f32; 3];
    let mut action = vec![0.0f32; batch * 3];
    let mut logp = vec![0.0f32; batch];
    let mut d_mean = vec![0.0f32; batch * 3];
    let mut d_log_std = vec![0.0f32; 3];
    let ones = vec![1.0f32; batch];
    let mut grad = vec![0.0f32; mlp.num_params()];
    let mut d_x = vec![0.0f32; batch * 11];
    let mut adam = Adam::new(AdamConfig::default(), mlp.num_params());
    let mut norm = RunningNorm::new(11);
    let mut x_norm = vec![0.0f32; batch * 11];
    let gaussian = DiagGaussian::new(3);
    let categorical = Categorical::new(3);
    let mut class = vec![0.0f32; batch];
    let mut d_logits = vec![0.0f32; batch * 3];

    // Warm up anything lazily initialised (CPU feature detection, faer's caches).
    mlp.forward(&x, batch, &mut scratch);
    mlp.backward(&x, &d_mean, &mut scratch, &mut grad, Some(&mut d_x));

    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for step in 0..3 {
        norm.update(&x);
        norm.normalize_into(&x, &mut x_norm, 10.0);
        mlp.forward_into(&x_norm, batch, &mut scratch, &mut mean);
        gaussian.sample_into(&mean, &log_std, &mut rng, &mut action);
        gaussian.log_prob_into(&mean, &log_std, &action, &mut logp);
        d_mean.fill(0.0);
        gaussian.log_prob_backward(&mean, &log_std, &action, &ones, &mut d_mean, &mut d_log_std);
        gaussian.entropy_backward(0.01, &mut d_log_std);
        categorical.sample_into(&mean, &mut rng, &mut class);
        categorical.log_prob_into(&mean, &class, &mut logp);
        categorical.log_prob_backward(&mean, &class, &ones, &mut d_logits);
        categorical.entropy_backward(&mean, &ones, &mut d_logits);
        grad.fill(0.0);
        mlp.backward(&x_norm, &d_mean, &mut scratch, &mut grad, Some(&mut d_x));
        mlp.input_gradient(&x_norm, &d_mean, &mut scratch, &mut d_x);
        clip_grad_norm(&mut [&mut grad[..], &mut d_log_std[..]], 0.5);
        adam.set_lr(1e-3 / (step + 1) as f32);
        adam.step(mlp.params_mut(), &grad);
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "allocations in the hot loop");
}
