//! Shared helpers of the llpm-sim integration tests.
#![allow(dead_code)]

use llpm_sim::{
    ActionSpace, AnyEnv, CarConfig, CarParamSet, Env, EnvConfig, EnvName, PathName, StepInfo,
};
use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// One config per env and car setting, including the car's noise, delay and bias options.
pub fn all_configs() -> Vec<(&'static str, EnvConfig)> {
    let car = |params, path, noisy: bool| EnvConfig {
        name: EnvName::Car,
        car: CarConfig {
            params,
            path,
            obs_noise_std: if noisy {
                [0.01, 0.01, 0.01, 0.01]
            } else {
                [0.0; 4]
            },
            delay_steps: usize::from(noisy) * 2,
            // The sub-period delay needs sub-steps: the hardware parameters have five.
            delay_s: if noisy && params == llpm_sim::CarParamSet::Hardware {
                0.1
            } else {
                0.0
            },
            accel_bias_mps2: if noisy { 0.05 } else { 0.0 },
            steer_bias_rad: if noisy { 0.01 } else { 0.0 },
            target_speed_mps: None,
            start_speed_mps: None,
        },
        ..EnvConfig::default()
    };
    vec![
        ("acrobot", EnvConfig::named("acrobot").unwrap()),
        (
            "car-sim-pythonrobotics",
            car(CarParamSet::Sim, PathName::Pythonrobotics, false),
        ),
        (
            "car-hardware-path-i",
            car(CarParamSet::Hardware, PathName::PathI, false),
        ),
        (
            "car-hardware-path-ii-noisy",
            car(CarParamSet::Hardware, PathName::PathIi, true),
        ),
        ("quadrotor", EnvConfig::named("quadrotor").unwrap()),
        (
            "hopper-standing",
            EnvConfig::named("hopper-standing").unwrap(),
        ),
        (
            "walker-standing",
            EnvConfig::named("walker-standing").unwrap(),
        ),
    ]
}

pub fn build(config: &EnvConfig) -> AnyEnv {
    AnyEnv::from_config(config).unwrap()
}

/// A uniformly random valid action.
pub fn random_action(space: &ActionSpace, rng: &mut ChaCha8Rng, out: &mut [f32]) {
    match space {
        ActionSpace::Discrete { n } => out[0] = rng.random_range(0..*n) as f32,
        ActionSpace::Continuous { low, high } => {
            for ((o, l), h) in out.iter_mut().zip(low).zip(high) {
                *o = rng.random_range(*l..=*h);
            }
        }
    }
}

/// Runs one episode from `reset(Some(seed))` under `policy` (env, observation, action out),
/// calling `each_step` after every step; returns the last step's result.
pub fn run_episode<E: Env>(
    env: &mut E,
    seed: u64,
    mut policy: impl FnMut(&E, &[f32], &mut [f32]),
    mut each_step: impl FnMut(&StepInfo),
) -> StepInfo {
    let mut obs = vec![0.0f32; env.spec().obs_dim()];
    let mut act = vec![0.0f32; env.spec().action_dim()];
    env.reset(Some(seed), &mut obs);
    loop {
        policy(env, &obs, &mut act);
        let info = env.step(&act, &mut obs).unwrap();
        each_step(&info);
        if info.terminated || info.truncated {
            return info;
        }
    }
}
