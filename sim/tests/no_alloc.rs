//! Steps allocate nothing: a counting global allocator around single-env and VecEnv steps.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{all_configs, random_action};
use llpm_sim::{AnyExpert, Env, Expert, VecEnv, VecStepOut};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn env_vec_env_and_expert_steps_do_not_allocate() {
    for (name, config) in all_configs() {
        let e = 8;
        let mut venv = VecEnv::from_config(&config, e, 1).unwrap();
        let spec = venv.spec().clone();
        let (od, ad) = (spec.obs_dim(), spec.action_dim());
        let mut obs = vec![0.0f32; e * od];
        let mut fin = vec![0.0f32; e * od];
        let (mut r, mut te, mut tr) = (vec![0.0f32; e], vec![0.0f32; e], vec![0.0f32; e]);
        let mut actions = vec![0.0f32; e * ad];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut expert = AnyExpert::for_env(venv.env(0));
        venv.reset(&mut obs).unwrap();
        let before = ALLOCS.load(Ordering::Relaxed);
        for t in 0..600 {
            for (i, a) in actions.chunks_mut(ad).enumerate() {
                if t % 2 == 0 {
                    random_action(&spec.action_space, &mut rng, a);
                } else {
                    expert.act(venv.env(i), &obs[i * od..(i + 1) * od], a);
                }
            }
            venv.step(
                &actions,
                VecStepOut {
                    obs: &mut obs,
                    task_reward: &mut r,
                    terminated: &mut te,
                    truncated: &mut tr,
                    final_obs: &mut fin,
                },
            )
            .unwrap();
            if venv.finished().len() > e {
                venv.clear_finished();
            }
        }
        let allocs = ALLOCS.load(Ordering::Relaxed) - before;
        assert_eq!(
            allocs, 0,
            "{name}: {allocs} allocations in 600 VecEnv steps"
        );
        let env = venv.env_mut(0);
        let mut o = vec![0.0f32; od];
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..100 {
            env.step(&actions[..ad], &mut o).unwrap();
        }
        assert_eq!(ALLOCS.load(Ordering::Relaxed) - before, 0, "{name}");
    }
}
