//! Steps allocate nothing: a counting global allocator around the physics step, single-env
//! and VecEnv steps, expert actions, and a renderer's per-step record and frames once made.
//!
//! Runs without libtest's harness (`harness = false` in `Cargo.toml`): the harness's own
//! thread allocates while it waits for a test, and this process-wide counter would count
//! that as well (it did, now and then, on a loaded machine).

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use common::{all_configs, random_action};
use llpm_sim::physics::{step, Data, Model};
use llpm_sim::render::Renderer;
use llpm_sim::{AnyExpert, Env, Expert, VecEnv, VecStepOut};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    physics_step_with_contacts_and_limits_does_not_allocate();
    env_vec_env_and_expert_steps_do_not_allocate();
    rendering_allocates_nothing_per_step_once_made();
    println!("no_alloc: physics, env, VecEnv and expert steps and rendering allocate nothing: ok");
}

fn physics_step_with_contacts_and_limits_does_not_allocate() {
    for m in [Model::hopper(), Model::walker2d()] {
        let mut d = Data::new(&m);
        d.ctrl.fill(0.7);
        let before = ALLOCS.load(Ordering::Relaxed);
        let mut rows = 0;
        for _ in 0..2000 {
            step(&m, &mut d);
            rows = rows.max(d.n_constraint_rows());
        }
        let allocs = ALLOCS.load(Ordering::Relaxed) - before;
        assert!(
            rows > 0,
            "{}: the rollout never touched a constraint",
            m.name
        );
        assert_eq!(allocs, 0, "{}: {allocs} allocations in 2000 steps", m.name);
    }
}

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

/// A renderer made and reset (its trace sized for an episode, its first frame drawn) records
/// and draws the rest of the episode without allocating.
fn rendering_allocates_nothing_per_step_once_made() {
    for (name, config) in all_configs() {
        let mut env = llpm_sim::AnyEnv::from_config(&config).unwrap();
        let mut expert = AnyExpert::for_env(&env);
        let spec = env.spec().clone();
        let (mut obs, mut act) = (
            vec![0.0f32; spec.obs_dim()],
            vec![0.0f32; spec.action_dim()],
        );
        let mut renderer = Renderer::new(64, 64);
        env.reset(Some(2), &mut obs);
        renderer.reset(&env);
        renderer.render(&env);
        let before = ALLOCS.load(Ordering::Relaxed);
        for _ in 0..spec.max_episode_steps.min(300) {
            expert.act(&env, &obs, &mut act);
            let info = env.step(&act, &mut obs).unwrap();
            renderer.record(&env);
            renderer.render(&env);
            if info.terminated || info.truncated {
                break;
            }
        }
        let allocs = ALLOCS.load(Ordering::Relaxed) - before;
        assert_eq!(
            allocs, 0,
            "{name}: {allocs} allocations rendering an episode"
        );
    }
}
