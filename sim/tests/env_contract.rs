//! Behaviour every env shares: action checking, state replay, rewards that ending early cannot
//! game, and allocation-free steps.

mod common;

use common::{all_configs, build, random_action, run_episode};
use llpm_sim::{ActionError, AnyEnv, AnyExpert, Env, EnvName, Expert, TerminationMeaning};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[test]
fn bad_actions_are_errors_and_leave_the_env_unchanged() {
    for (name, config) in all_configs() {
        let mut env = build(&config);
        let spec = env.spec().clone();
        let mut obs = vec![0.0f32; spec.obs_dim()];
        env.reset(Some(1), &mut obs);
        let mut before = vec![0.0; spec.state_dim()];
        env.state_into(&mut before);
        let d = spec.action_dim();
        let too_long = vec![0.0f32; d + 1];
        assert!(
            matches!(env.step(&too_long, &mut obs), Err(ActionError::Len { .. })),
            "{name}"
        );
        assert!(
            matches!(env.step(&[], &mut obs), Err(ActionError::Len { .. })),
            "{name}"
        );
        let mut nan = vec![0.0f32; d];
        nan[d - 1] = f32::NAN;
        assert!(
            matches!(env.step(&nan, &mut obs), Err(ActionError::NotFinite { .. })),
            "{name}"
        );
        if let llpm_sim::ActionSpace::Discrete { n } = spec.action_space {
            assert!(matches!(
                env.step(&[n as f32], &mut obs),
                Err(ActionError::Discrete { .. })
            ));
            assert!(matches!(
                env.step(&[0.5], &mut obs),
                Err(ActionError::Discrete { .. })
            ));
        }
        let mut after = vec![0.0; spec.state_dim()];
        env.state_into(&mut after);
        assert_eq!(before, after, "{name}: a rejected action moved the env");
    }
}

#[test]
fn continuous_actions_outside_the_box_are_clipped() {
    for (name, config) in all_configs() {
        let env = build(&config);
        if matches!(
            env.spec().action_space,
            llpm_sim::ActionSpace::Discrete { .. }
        ) {
            continue;
        }
        let d = env.spec().action_dim();
        let (mut a, mut b) = (env.clone(), env.clone());
        let mut obs = vec![0.0f32; env.spec().obs_dim()];
        a.reset(Some(3), &mut obs);
        b.reset(Some(3), &mut obs);
        let (ia, ib) = (
            a.step(&vec![5.0; d], &mut obs).unwrap(),
            b.step(&vec![1.0; d], &mut obs).unwrap(),
        );
        let (mut sa, mut sb) = (
            vec![0.0; a.spec().state_dim()],
            vec![0.0; b.spec().state_dim()],
        );
        a.state_into(&mut sa);
        b.state_into(&mut sb);
        assert_eq!(sa, sb, "{name}");
        assert_eq!(ia, ib, "{name}");
    }
}

#[test]
fn a_saved_state_replays_the_same_trajectory() {
    for (name, config) in all_configs() {
        let mut env = build(&config);
        let spec = env.spec().clone();
        let mut obs = vec![0.0f32; spec.obs_dim()];
        let mut act = vec![0.0f32; spec.action_dim()];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        env.reset(Some(2), &mut obs);
        for _ in 0..7 {
            random_action(&spec.action_space, &mut rng, &mut act);
            env.step(&act, &mut obs).unwrap();
        }
        let mut saved = vec![0.0; spec.state_dim()];
        env.state_into(&mut saved);
        let actions: Vec<Vec<f32>> = (0..20)
            .map(|_| {
                random_action(&spec.action_space, &mut rng, &mut act);
                act.clone()
            })
            .collect();
        let run = |env: &mut AnyEnv| {
            let mut states = Vec::new();
            let mut o = vec![0.0f32; spec.obs_dim()];
            for a in &actions {
                let info = env.step(a, &mut o).unwrap();
                let mut s = vec![0.0; spec.state_dim()];
                env.state_into(&mut s);
                env.observe_into(&mut o);
                states.push((s, o.clone(), info));
            }
            states
        };
        let first = run(&mut env);
        let mut fresh = build(&config);
        fresh.reset(Some(99), &mut obs);
        fresh.set_state(&saved).unwrap();
        assert_eq!(run(&mut fresh), first, "{name}");
        assert!(fresh.set_state(&saved[1..]).is_err(), "{name}");
    }
}

fn mean_return(
    env: &mut AnyEnv,
    episodes: u64,
    mut policy: impl FnMut(&AnyEnv, &[f32], &mut [f32]),
) -> (f64, f64) {
    let (mut ret, mut len) = (0.0, 0.0);
    for seed in 0..episodes {
        run_episode(env, seed, &mut policy, |info| {
            ret += f64::from(info.task_reward);
            len += 1.0;
        });
    }
    (ret / episodes as f64, len / episodes as f64)
}

/// Per-step rewards of failure-terminating envs lie in [0, 1] (the car's in [−1, 2], and
/// leaving its track charges −1 for each step left of the time limit, the least a step can
/// earn), so a policy that ends the episode at once scores no better than a random one, and
/// the expert scores best.
#[test]
fn ending_early_never_beats_random_and_expert_beats_both() {
    for (name, config) in all_configs() {
        let mut env = build(&config);
        let space = env.spec().action_space.clone();
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let (random, random_len) =
            mean_return(&mut env, 20, |_, _, a| random_action(&space, &mut rng, a));
        let mut expert = AnyExpert::for_env(&env);
        let (expert_ret, expert_len) = mean_return(&mut env, 20, |e, o, a| expert.act(e, o, a));
        match env.spec().termination {
            TerminationMeaning::Failure => {
                // Full throttle and full steering / full roll / full joint torque: leaves the
                // track, crashes or falls fast.
                let crash = |e: &AnyEnv, _: &[f32], a: &mut [f32]| match e.name() {
                    EnvName::Quadrotor => a.copy_from_slice(&[1.0, -1.0, 1.0, 1.0]),
                    EnvName::WalkerStanding => a.fill(-1.0),
                    _ => a.fill(1.0),
                };
                let (early, early_len) = mean_return(&mut env, 20, crash);
                eprintln!("{name}: crash-at-once {early:.2} ({early_len:.1} steps) random {random:.2} ({random_len:.1}) expert {expert_ret:.2} ({expert_len:.1})");
                assert!(
                    early_len < random_len,
                    "{name}: the crash policy should end sooner"
                );
                assert!(
                    early <= random,
                    "{name}: ending early {early} beats random {random}"
                );
                assert!(expert_ret > random, "{name}");
            }
            TerminationMeaning::Success => {
                // Acrobot: −1 per step until the goal, so reaching it sooner is better.
                eprintln!("{name}: random {random:.2} ({random_len:.1} steps) expert {expert_ret:.2} ({expert_len:.1})");
                assert!(expert_ret > random && expert_len < random_len, "{name}");
            }
        }
    }
}
