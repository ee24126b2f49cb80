//! MLP throughput, single thread (`Par::Seq`): forward+backward samples/s for 64×64 and
//! 256×256 tanh MLPs (11 inputs, 3 outputs, as a Hopper policy) at batch 64 and 2048, and
//! forward only at batch 1 and 64 (an actor's per-step call). Run: `cargo bench -p llpm-nn`.
//! The allocation columns should read 0: passes work in a preallocated `MlpScratch`.

use divan::counter::ItemsCount;
use divan::{black_box, Bencher};
use llpm_nn::{Activation, Init, Mlp, MlpScratch};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static ALLOC: divan::AllocProfiler = divan::AllocProfiler::system();

const INPUT: usize = 11;
const OUTPUT: usize = 3;

fn main() {
    divan::main();
}

struct Setup {
    mlp: Mlp,
    scratch: MlpScratch,
    x: Vec<f32>,
    d_y: Vec<f32>,
    grad: Vec<f32>,
}

fn setup(hidden: usize, batch: usize) -> Setup {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mlp = Mlp::with_init(
        &[INPUT, hidden, hidden, OUTPUT],
        &[Activation::Tanh, Activation::Tanh, Activation::Identity],
        Init::Orthogonal { gain: 2f32.sqrt() },
        &mut rng,
    );
    let scratch = mlp.scratch(batch);
    let x = (0..batch * INPUT)
        .map(|_| rng.random_range(-2.0..2.0))
        .collect();
    let d_y = (0..batch * OUTPUT)
        .map(|_| rng.random_range(-1.0..1.0))
        .collect();
    let grad = vec![0.0; mlp.num_params()];
    Setup {
        mlp,
        scratch,
        x,
        d_y,
        grad,
    }
}

fn forward_backward(bencher: Bencher, hidden: usize, batch: usize) {
    let Setup {
        mlp,
        mut scratch,
        x,
        d_y,
        mut grad,
    } = setup(hidden, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        grad.fill(0.0);
        mlp.forward(black_box(&x), batch, &mut scratch);
        mlp.backward(&x, black_box(&d_y), &mut scratch, &mut grad, None);
        black_box(&grad);
    });
}

fn forward(bencher: Bencher, hidden: usize, batch: usize) {
    let Setup {
        mlp,
        mut scratch,
        x,
        ..
    } = setup(hidden, batch);
    bencher.counter(ItemsCount::new(batch)).bench_local(|| {
        black_box(mlp.forward(black_box(&x), batch, &mut scratch));
    });
}

/// 11 → 64 → 64 → 3 tanh, forward + backward (parameter gradients), samples/s.
#[divan::bench(args = [64, 2048])]
fn fwd_bwd_64x64(bencher: Bencher, batch: usize) {
    forward_backward(bencher, 64, batch);
}

/// 11 → 256 → 256 → 3 tanh, forward + backward (parameter gradients), samples/s.
#[divan::bench(args = [64, 2048])]
fn fwd_bwd_256x256(bencher: Bencher, batch: usize) {
    forward_backward(bencher, 256, batch);
}

/// 11 → 64 → 64 → 3 tanh, forward only, samples/s.
#[divan::bench(args = [1, 64])]
fn forward_64x64(bencher: Bencher, batch: usize) {
    forward(bencher, 64, batch);
}

/// 11 → 256 → 256 → 3 tanh, forward only, samples/s.
#[divan::bench(args = [1, 64])]
fn forward_256x256(bencher: Bencher, batch: usize) {
    forward(bencher, 256, batch);
}
