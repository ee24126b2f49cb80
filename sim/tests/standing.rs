//! Hopper and Walker standing: Gymnasium's observation and reset, the expert's bar, and
//! that doing nothing, acting randomly or ending at once all score below the expert.
//!
//! `cargo test --release -p llpm-sim --test standing` (the 100-episode figures:
//! `-- --ignored --nocapture`).

mod common;

use common::run_episode;
use llpm_sim::{Env, Expert, Robot, Standing, StandingConfig, StandingExpert};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn envs() -> [Standing; 2] {
    [
        Standing::hopper(&StandingConfig::default()).unwrap(),
        Standing::walker(&StandingConfig::default()).unwrap(),
    ]
}

/// Outcome of a batch of episodes.
#[derive(Debug, Clone, Copy)]
struct Outcome {
    /// Fraction of episodes that reached the time limit without terminating.
    standing: f64,
    mean_return: f64,
    mean_len: f64,
}

/// Runs episodes with seeds `seeds` under `policy`.
fn run(
    env: &mut Standing,
    seeds: std::ops::Range<u64>,
    mut policy: impl FnMut(&Standing, &[f32], &mut [f32]),
) -> Outcome {
    let n = (seeds.end - seeds.start) as f64;
    let (mut standing, mut ret, mut len) = (0.0, 0.0, 0.0);
    for seed in seeds {
        let last = run_episode(env, seed, &mut policy, |info| {
            ret += f64::from(info.task_reward);
            len += 1.0;
        });
        if !last.terminated {
            standing += 1.0;
        }
    }
    Outcome {
        standing: standing / n,
        mean_return: ret / n,
        mean_len: len / n,
    }
}

fn expert(env: &mut Standing, seeds: std::ops::Range<u64>) -> Outcome {
    let mut x = StandingExpert::for_env(env);
    run(env, seeds, |e, o, a| x.act(e, o, a))
}

fn random(env: &mut Standing, seeds: std::ops::Range<u64>) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    run(env, seeds, |_, _, a| {
        a.iter_mut().for_each(|x| *x = rng.random_range(-1.0..=1.0))
    })
}

fn zero(env: &mut Standing, seeds: std::ops::Range<u64>) -> Outcome {
    run(env, seeds, |_, _, a| a.fill(0.0))
}

#[test]
fn spec_follows_gymnasium_v5() {
    let [hopper, walker] = envs();
    for (env, obs, act) in [(&hopper, 11, 3), (&walker, 17, 6)] {
        let spec = env.spec();
        assert_eq!((spec.obs_dim(), spec.action_dim()), (obs, act));
        assert_eq!(spec.state_dim(), 2 * (obs + 1) / 2 + 1);
        assert!((spec.dt_s - 0.008).abs() < 1e-15 && llpm_sim::standing::FRAME_SKIP == 4);
        assert_eq!(spec.max_episode_steps, 1000);
        assert_eq!(spec.termination, llpm_sim::TerminationMeaning::Failure);
        assert_eq!(spec.obs_names[0], "qpos.rootz");
        let pose = env.robot().standing_pose();
        assert_eq!(spec.goal_obs.len(), obs);
        for (g, p) in spec.goal_obs.iter().zip(pose) {
            assert_eq!(*g, *p as f32);
        }
        assert!(spec.goal_obs[pose.len()..].iter().all(|v| *v == 0.0));
    }
    assert_eq!(hopper.spec().name, "hopper-standing");
    assert_eq!(walker.spec().name, "walker-standing");
}

#[test]
fn reset_adds_uniform_noise_to_qpos0_and_zero_velocity() {
    for mut env in envs() {
        let eps = env.reset_noise();
        let nq = env.model().nq();
        let mut qpos0 = vec![0.0; nq];
        env.model().qpos0_into(&mut qpos0);
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        let (mut max_q, mut max_v) = (0.0f64, 0.0f64);
        for seed in 0..50 {
            env.reset(Some(seed), &mut obs);
            let d = env.data();
            for (q, q0) in d.qpos.iter().zip(&qpos0) {
                max_q = max_q.max((q - q0).abs());
            }
            for v in &d.qvel {
                max_v = max_v.max(v.abs());
            }
            for (o, q) in obs.iter().zip(&d.qpos[1..]) {
                assert_eq!(*o, *q as f32);
            }
            for (o, v) in obs[nq - 1..].iter().zip(&d.qvel) {
                assert_eq!(*o, *v as f32);
            }
            assert_eq!(env.steps(), 0);
        }
        assert!(max_q <= eps && max_q > 0.9 * eps, "{max_q} vs {eps}");
        assert!(max_v <= eps && max_v > 0.9 * eps, "{max_v} vs {eps}");
    }
}

#[test]
fn observed_velocities_are_clipped_to_ten() {
    for mut env in envs() {
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        env.reset(Some(0), &mut obs);
        let mut state = vec![0.0; env.spec().state_dim()];
        env.state_into(&mut state);
        let nq = env.model().nq();
        state[nq + 3] = 25.0;
        state[nq + 4] = -25.0;
        env.set_state(&state).unwrap();
        env.observe_into(&mut obs);
        assert_eq!((obs[nq - 1 + 3], obs[nq - 1 + 4]), (10.0, -10.0));
    }
}

#[test]
fn standing_pose_is_the_pose_the_expert_holds() {
    for robot in [Robot::Hopper, Robot::Walker] {
        let config = StandingConfig {
            reset_noise: 0.0,
            ..StandingConfig::default()
        };
        let mut env = Standing::from_config(robot, &config).unwrap();
        let mut x = StandingExpert::for_env(&env);
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        let mut act = vec![0.0f32; env.spec().action_dim()];
        env.reset(Some(0), &mut obs);
        // Mean pose over the second half of a noise-free episode (the walker keeps a small
        // limit cycle of |q̇| < 0.1 rad/s, the hopper comes to rest).
        let nq = env.model().nq();
        let (mut mean, mut max_vel, mut min_reward) = (vec![0.0; nq - 1], 0.0f64, 1.0f32);
        for t in 0..1000 {
            x.act(&env, &obs, &mut act);
            let info = env.step(&act, &mut obs).unwrap();
            if t >= 500 {
                for (m, q) in mean.iter_mut().zip(&env.data().qpos[1..]) {
                    *m += q / 500.0;
                }
                let v = env.data().qvel.iter().fold(0.0f64, |a, v| a.max(v.abs()));
                max_vel = max_vel.max(v);
                min_reward = min_reward.min(info.task_reward);
            }
        }
        let pose = robot.standing_pose();
        eprintln!("{robot:?}: mean pose {mean:?}, max |qvel| {max_vel}, min reward {min_reward}");
        for (i, (q, p)) in mean.iter().zip(pose).enumerate() {
            assert!(
                (q - p).abs() < 1e-4,
                "{robot:?} qpos[{}] = {q}, s* has {p}",
                i + 1
            );
        }
        assert!(max_vel < 0.15, "{robot:?}: |qvel| up to {max_vel}");
        assert!(min_reward > 0.99, "{robot:?}: reward {min_reward} near s*");
    }
}

#[test]
fn expert_stands_through_19_of_20_episodes_and_random_falls_early() {
    for mut env in envs() {
        let name = env.spec().name.clone();
        let x = expert(&mut env, 0..20);
        let r = random(&mut env, 0..20);
        eprintln!("{name}: expert {x:?}, random {r:?}");
        assert!(x.standing >= 0.95, "{name}: expert {x:?}");
        assert!(
            r.standing == 0.0 && r.mean_len < 100.0,
            "{name}: random {r:?}"
        );
        assert!(x.mean_return > 10.0 * r.mean_return, "{name}");
    }
}

#[test]
fn doing_nothing_falls_from_the_default_reset_noise() {
    for mut env in envs() {
        let z = zero(&mut env, 0..20);
        assert_eq!(z.standing, 0.0, "{}: {z:?}", env.spec().name);
        assert!(z.mean_len < 200.0, "{}: {z:?}", env.spec().name);
    }
}

/// A policy that makes the env terminate on (nearly) the first step scores no more than a
/// random one: rewards are non-negative and the terminating step pays 0.
#[test]
fn terminating_at_once_never_beats_random() {
    for mut env in envs() {
        let name = env.spec().name.clone();
        let r = random(&mut env, 0..20);
        // Full torque on every joint: fastest way down of the constant actions tried.
        let crash = |env: &mut Standing, sign: f32| run(env, 0..20, |_, _, a| a.fill(sign));
        let (up, down) = (crash(&mut env, 1.0), crash(&mut env, -1.0));
        let early = if up.mean_len < down.mean_len {
            up
        } else {
            down
        };
        eprintln!("{name}: terminate-at-once {early:?}, random {r:?}");
        assert!(early.mean_len <= r.mean_len, "{name}: {early:?} vs {r:?}");
        assert!(
            early.mean_return <= r.mean_return,
            "{name}: {early:?} vs {r:?}"
        );
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        env.reset(Some(0), &mut obs);
        let mut state = vec![0.0; env.spec().state_dim()];
        env.state_into(&mut state);
        state[1] = 0.3; // torso on the floor: the next step terminates and pays nothing
        env.set_state(&state).unwrap();
        let act = vec![0.0f32; env.spec().action_dim()];
        let info = env.step(&act, &mut obs).unwrap();
        assert!(
            info.terminated && info.task_reward == 0.0,
            "{name}: {info:?}"
        );
    }
}

/// The full measurement behind the expert's figures: 100 seeded episodes per policy.
#[test]
#[ignore = "measurement"]
fn expert_random_and_zero_action_figures_over_100_episodes() {
    for mut env in envs() {
        let name = env.spec().name.clone();
        let eps = env.reset_noise();
        for (policy, o) in [
            ("expert", expert(&mut env, 0..100)),
            ("random", random(&mut env, 0..100)),
            ("zero", zero(&mut env, 0..100)),
        ] {
            eprintln!(
                "{name} (reset noise {eps}): {policy:>6}: standing 1000 steps {:.0}%, mean \
                 return {:.1}, mean length {:.1}",
                100.0 * o.standing,
                o.mean_return,
                o.mean_len
            );
        }
    }
}
