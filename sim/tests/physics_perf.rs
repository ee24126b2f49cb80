//! Physics steps per second on Hopper and Walker2d (ignored by default: a measurement, not a
//! test). Same scenario as `python3 tools/mujoco_reference.py --bench` (MuJoCo's C loop):
//! zero-control collapse from qpos0, contacts and limits on, 20 000 steps, best of 5. Then the
//! standing envs' control step under the balance expert (the training workload).
//!
//! `cargo test --release -p llpm-sim --test physics_perf -- --ignored --nocapture`
//!
//! `LLPM_PERF_MODEL=hopper` (or `walker2d`, `hopper-standing`, `walker2d-standing`) runs one
//! scenario only, e.g. under `perf record`.

use std::time::Instant;

use llpm_sim::physics::{step, Data, Model};

const STEPS: usize = 20_000;
const REPEATS: usize = 5;

#[test]
#[ignore = "measurement"]
fn physics_steps_per_second() {
    collapse();
    standing_envs();
}

fn collapse() {
    let only = std::env::var("LLPM_PERF_MODEL").ok();
    for m in [Model::hopper(), Model::walker2d()] {
        if only.as_deref().is_some_and(|name| name != m.name) {
            continue;
        }
        let mut d = Data::new(&m);
        let mut best = f64::INFINITY;
        let mut rows = 0;
        let mut sweeps = 0;
        for _ in 0..REPEATS {
            d.reset(&m);
            rows = 0;
            sweeps = 0;
            let t0 = Instant::now();
            for _ in 0..STEPS {
                step(&m, &mut d);
                rows += d.n_constraint_rows();
                sweeps += d.solver_iterations();
            }
            best = best.min(t0.elapsed().as_secs_f64());
        }
        eprintln!(
            "{}: llpm {:.0} physics steps/s (zero-control collapse, {STEPS} steps, best of \
             {REPEATS}; mean constraint rows {:.1}, factorisations of M + JᵀDJ {:.1})",
            m.name,
            STEPS as f64 / best,
            rows as f64 / STEPS as f64,
            sweeps as f64 / STEPS as f64
        );
    }
}

/// The standing envs' control step (4 physics steps, the constraint solver started cold each
/// control step, observation and reward), driven by the balance expert, episodes reset when
/// they end.
fn standing_envs() {
    use llpm_sim::{Env, Expert, Standing, StandingConfig, StandingExpert};
    const ENV_STEPS: usize = 5_000;
    let only = std::env::var("LLPM_PERF_MODEL").ok();
    let config = StandingConfig::default();
    for mut env in [
        Standing::hopper(&config).unwrap(),
        Standing::walker(&config).unwrap(),
    ] {
        let name = format!("{}-standing", env.model().name);
        if only.as_deref().is_some_and(|only| only != name) {
            continue;
        }
        let mut expert = StandingExpert::for_env(&env);
        let (mut obs, mut act) = (
            vec![0.0f32; env.spec().obs_dim()],
            vec![0.0f32; env.spec().action_space.dim()],
        );
        let mut best = f64::INFINITY;
        for _ in 0..REPEATS {
            env.reset(Some(0), &mut obs);
            let t0 = Instant::now();
            for _ in 0..ENV_STEPS {
                expert.act(&env, &obs, &mut act);
                let info = env.step(&act, &mut obs).unwrap();
                if info.terminated || info.truncated {
                    env.reset(None, &mut obs);
                }
            }
            best = best.min(t0.elapsed().as_secs_f64());
        }
        eprintln!(
            "{name}: {:.0} env steps/s = {:.0} physics steps/s (balance expert, {ENV_STEPS} \
             env steps, best of {REPEATS})",
            ENV_STEPS as f64 / best,
            (ENV_STEPS * llpm_sim::standing::FRAME_SKIP) as f64 / best,
        );
    }
}
