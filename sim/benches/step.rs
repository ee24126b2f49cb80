//! Env steps per second: one env, and `VecEnv` of E = 64 with and without rayon.
//!
//! `cargo bench -p llpm-sim --bench step`. Items/s counts env steps. Actions are pre-drawn
//! random valid actions (the policy costs nothing here); an ended episode is reset inside the
//! timed loop, as in training.

use divan::counter::ItemsCount;
use divan::{AllocProfiler, Bencher};
use llpm_sim::{ActionSpace, AnyEnv, Env, EnvConfig, VecEnv, VecStepOut};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

#[global_allocator]
static ALLOC: AllocProfiler = AllocProfiler::system();

const ENVS: &[&str] = &[
    "acrobot",
    "car-sim",
    "car-hardware",
    "quadrotor",
    "hopper-standing",
    "walker-standing",
];
const STEPS: usize = 1000;

fn config(name: &str) -> EnvConfig {
    let toml = match name {
        "acrobot" => "name = \"acrobot\"",
        "car-sim" => "name = \"car\"",
        "car-hardware" => "name = \"car\"\n[car]\nparams = \"hardware\"\npath = \"path-ii\"",
        "quadrotor" => "name = \"quadrotor\"",
        "hopper-standing" => "name = \"hopper-standing\"",
        "walker-standing" => "name = \"walker-standing\"",
        _ => unreachable!(),
    };
    toml::from_str(toml).unwrap()
}

fn actions(space: &ActionSpace, n: usize) -> Vec<f32> {
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let d = space.dim();
    let mut out = vec![0.0; n * d];
    for a in out.chunks_mut(d) {
        match space {
            ActionSpace::Discrete { n } => a[0] = rng.random_range(0..*n) as f32,
            ActionSpace::Continuous { .. } => {
                a.iter_mut().for_each(|x| *x = rng.random_range(-0.3..0.3))
            }
        }
    }
    out
}

fn main() {
    divan::main();
}

#[divan::bench(args = ENVS)]
fn single_env(bencher: Bencher, name: &str) {
    let mut env = AnyEnv::from_config(&config(name)).unwrap();
    let (od, ad) = (env.spec().obs_dim(), env.spec().action_dim());
    let acts = actions(&env.spec().action_space, STEPS);
    let mut obs = vec![0.0f32; od];
    env.reset(Some(1), &mut obs);
    bencher.counter(ItemsCount::new(STEPS)).bench_local(|| {
        for a in acts.chunks(ad) {
            let info = env.step(a, &mut obs).unwrap();
            if info.terminated || info.truncated {
                env.reset(None, &mut obs);
            }
        }
    });
}

fn vec_env(bencher: Bencher, name: &str, parallel: bool) {
    const E: usize = 64;
    const T: usize = 50;
    let mut venv = VecEnv::from_config(&config(name), E, 1).unwrap();
    venv.set_parallel(parallel);
    let (od, ad) = (venv.spec().obs_dim(), venv.spec().action_dim());
    let acts = actions(&venv.spec().action_space, T * E);
    let mut obs = vec![0.0f32; E * od];
    let mut fin = vec![0.0f32; E * od];
    let (mut r, mut te, mut tr) = (vec![0.0f32; E], vec![0.0f32; E], vec![0.0f32; E]);
    venv.reset(&mut obs).unwrap();
    bencher.counter(ItemsCount::new(T * E)).bench_local(|| {
        for a in acts.chunks(E * ad) {
            let out = VecStepOut {
                obs: &mut obs,
                task_reward: &mut r,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fin,
            };
            venv.step(a, out).unwrap();
        }
        venv.clear_finished();
    });
}

#[divan::bench(args = ENVS)]
fn vec_env_64_sequential(bencher: Bencher, name: &str) {
    vec_env(bencher, name, false);
}

#[divan::bench(args = ENVS)]
fn vec_env_64_rayon(bencher: Bencher, name: &str) {
    vec_env(bencher, name, true);
}
