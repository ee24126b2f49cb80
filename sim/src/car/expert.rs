//! [`StanleyExpert`]: Stanley steering on front-axle errors, and P speed control.

use super::env::Car;
use super::spline::wrap_angle;
use crate::env::{Env, Expert};

/// Stanley lateral control (Hoffmann et al. 2007, as in PythonRobotics) plus proportional
/// speed control, for [`Car`].
///
/// Reads the simulator (the observation holds rear-axle errors): with an actuation delay it
/// first predicts the pose after the already-queued actions (a Smith predictor on the exact
/// model), then steers from that pose's front-axle projection:
/// `δ = θ_e,f + atan2(−k d_e,f, k_soft + v)` where `θ_e,f`, `d_e,f` are the front axle's
/// heading and signed lateral errors (with the front axle on a curve, `θ_e,f` already holds the
/// steady-state steering angle, so no curvature feed-forward is added); `a = k_p (V_t − v)`. Both normalised by the car's
/// limits and clipped to `[−1, 1]`, after subtracting the configured actuator biases (the
/// expert knows the calibration). Deterministic; noise-free (reads the simulator, not the
/// noisy observation).
#[derive(Debug, Clone)]
pub struct StanleyExpert {
    /// Cross-track gain `k` (1/s).
    pub k: f64,
    /// Softening speed `k_soft` (m/s) so the cross-track term stays bounded at low speed.
    pub k_soft: f64,
    /// Speed gain `k_p` (1/s).
    pub k_p: f64,
}

impl StanleyExpert {
    /// Gains tuned for the car's parameter set by the sweep `stanley_gain_sweep`: `k = 1.2`
    /// for `sim` (`Δt = 0.1 s`), `k = 0.5` for the coarse `Δt = 0.5 s` of `hardware`;
    /// `k_soft = 0.2 V_t`, `k_p = 1`.
    pub fn for_env(env: &Car) -> Self {
        let p = env.params();
        let k = if p.dt_s > 0.25 { 0.5 } else { 1.2 };
        Self {
            k,
            k_soft: 0.2 * p.target_speed_mps,
            k_p: 1.0,
        }
    }
}

impl Expert<Car> for StanleyExpert {
    fn act(&mut self, env: &Car, _obs: &[f32], action_out: &mut [f32]) {
        assert_eq!(action_out.len(), env.spec().action_dim());
        let p = env.params();
        let pose = env.pose_after_delay();
        let [_, _, yaw, v] = pose;
        let front = env.front_axle_projection_of(&pose);
        let theta_e = wrap_angle(front.yaw - yaw);
        let delta = theta_e + (-self.k * front.lateral).atan2(self.k_soft + v);
        let accel = self.k_p * (p.target_speed_mps - v) - env.config().accel_bias_mps2;
        let delta = delta - env.config().steer_bias_rad;
        action_out[0] = (accel / p.max_accel_mps2).clamp(-1.0, 1.0) as f32;
        action_out[1] = (delta / p.max_steer_rad).clamp(-1.0, 1.0) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::car::{CarConfig, CarParamSet, PathName};
    use crate::env::run_expert_episode;

    /// Tracking figures of an expert over `episodes` seeded resets.
    #[derive(Debug)]
    struct Tracking {
        mean_abs_lateral: f64,
        mean_abs_heading: f64,
        max_abs_lateral: f64,
        /// Largest |d_e| after the first 5 s of each episode (once the reset offset is
        /// absorbed).
        max_abs_lateral_settled: f64,
        reached_end: usize,
        mean_return: f64,
    }

    fn measure(config: &CarConfig, expert: &mut impl Expert<Car>, episodes: u64) -> Tracking {
        let mut env = Car::from_config(config).unwrap();
        let (mut sum_d, mut sum_th, mut max_d, mut n, mut ends, mut ret) =
            (0.0, 0.0, 0.0f64, 0usize, 0, 0.0);
        let mut max_settled = 0.0f64;
        for seed in 0..episodes {
            let last = run_expert_episode(&mut env, expert, seed, |env, info| {
                ret += f64::from(info.task_reward);
                let (th, d) = env.errors();
                sum_d += d.abs();
                sum_th += th.abs();
                max_d = max_d.max(d.abs());
                if env.steps_taken() as f64 * env.spec().dt_s > 5.0 {
                    max_settled = max_settled.max(d.abs());
                }
                n += 1;
            });
            if !last.terminated && env.steps_taken() < env.spec().max_episode_steps {
                ends += 1;
            }
        }
        Tracking {
            mean_abs_lateral: sum_d / n as f64,
            mean_abs_heading: sum_th / n as f64,
            max_abs_lateral: max_d,
            max_abs_lateral_settled: max_settled,
            reached_end: ends,
            mean_return: ret / episodes as f64,
        }
    }

    /// The configs the expert is measured on: PythonRobotics' path with the full-size car,
    /// paths I and II with the robot car.
    fn cases() -> [CarConfig; 3] {
        [
            (CarParamSet::Sim, PathName::Pythonrobotics),
            (CarParamSet::Hardware, PathName::PathI),
            (CarParamSet::Hardware, PathName::PathIi),
        ]
        .map(|(params, path)| CarConfig {
            params,
            path,
            ..CarConfig::default()
        })
    }

    #[test]
    #[ignore = "tuning sweep: cargo test --release -p llpm-sim -- --ignored stanley_gain_sweep --nocapture"]
    fn stanley_gain_sweep() {
        for config in cases() {
            let env = Car::from_config(&config).unwrap();
            for k in [0.3, 0.5, 0.8, 1.2, 2.0, 3.0, 5.0] {
                let mut e = StanleyExpert {
                    k,
                    ..StanleyExpert::for_env(&env)
                };
                let t = measure(&config, &mut e, 10);
                eprintln!("{} k {k}: {t:?}", config.path.as_str());
            }
        }
    }

    #[test]
    fn stanley_expert_tracks_every_path() {
        for config in cases() {
            let env = Car::from_config(&config).unwrap();
            let t = measure(&config, &mut StanleyExpert::for_env(&env), 10);
            let path = config.path.as_str();
            eprintln!("{path}: {t:?}");
            let half_width = env.params().track_half_width_m;
            assert_eq!(t.reached_end, 10, "{path}: {t:?}");
            assert!(t.max_abs_lateral < 0.5 * half_width, "{path}: {t:?}");
            assert!(t.mean_abs_lateral < 0.1 * half_width, "{path}: {t:?}");
            assert!(t.mean_abs_heading < 0.05, "{path}: {t:?}");
            assert!(
                t.max_abs_lateral_settled < 0.15 * half_width,
                "{path}: {t:?}"
            );
            assert!(t.mean_return > 0.0);
        }
    }

    /// A driver that steers as the expert and does something else with the pedals or wheel.
    struct Variant {
        stanley: StanleyExpert,
        /// Speed held, as a fraction of `V_t` (0: brake to a stop).
        speed_fraction: f64,
        /// Full left lock instead of the expert's steering.
        steer_off: bool,
    }

    impl Expert<Car> for Variant {
        fn act(&mut self, env: &Car, obs: &[f32], action_out: &mut [f32]) {
            self.stanley.act(env, obs, action_out);
            let p = env.params();
            let v = env.pose_after_delay()[3];
            let target = self.speed_fraction * p.target_speed_mps;
            let accel = if self.speed_fraction == 0.0 {
                -p.max_accel_mps2
            } else {
                self.stanley.k_p * (target - v)
            };
            action_out[0] = (accel / p.max_accel_mps2).clamp(-1.0, 1.0) as f32;
            if self.steer_off {
                action_out[1] = 1.0;
            }
        }
    }

    #[test]
    fn driving_slowly_stopping_or_leaving_the_track_scores_below_the_expert() {
        // The task return counts tracking quality per unit of path progress: a slow car that
        // tracks the centreline perfectly must not out-score the expert by driving longer.
        for config in cases() {
            let env = Car::from_config(&config).unwrap();
            let path = config.path.as_str();
            let expert = measure(&config, &mut StanleyExpert::for_env(&env), 5).mean_return;
            let variant = |speed_fraction, steer_off| Variant {
                stanley: StanleyExpert::for_env(&env),
                speed_fraction,
                steer_off,
            };
            for (name, mut driver) in [
                ("half speed on the centreline", variant(0.5, false)),
                ("two-thirds speed", variant(2.0 / 3.0, false)),
                ("stops", variant(0.0, false)),
                ("drives off", variant(1.0, true)),
            ] {
                let t = measure(&config, &mut driver, 5);
                eprintln!(
                    "{path}: {name}: {:.1} vs the expert's {expert:.1}",
                    t.mean_return
                );
                assert!(
                    t.mean_return < 0.9 * expert,
                    "{path}: {name} returns {:.1}, the expert {expert:.1}: {t:?}",
                    t.mean_return
                );
            }
        }
    }

    #[test]
    #[ignore = "measurement: cargo test --release -p llpm-sim -- --ignored car_expert_100 --nocapture"]
    fn car_expert_100_seed_measurement() {
        for config in cases() {
            let env = Car::from_config(&config).unwrap();
            let t = measure(&config, &mut StanleyExpert::for_env(&env), 100);
            eprintln!("{}: {t:?}", config.path.as_str());
        }
    }

    #[test]
    fn stanley_expert_tracks_with_delay_noise_and_bias() {
        for path in [PathName::PathI, PathName::PathIi] {
            let config = CarConfig {
                params: CarParamSet::Hardware,
                path,
                obs_noise_std: [0.01; 4],
                delay_steps: 2,
                delay_s: 0.0,
                accel_bias_mps2: 0.05,
                steer_bias_rad: 0.02,
                target_speed_mps: None,
            };
            let env = Car::from_config(&config).unwrap();
            let t = measure(&config, &mut StanleyExpert::for_env(&env), 10);
            let path = path.as_str();
            eprintln!("{path} delay 2 + noise + bias: {t:?}");
            assert_eq!(t.reached_end, 10, "{path}: {t:?}");
            assert!(
                t.mean_abs_lateral < 0.1 * env.params().track_half_width_m,
                "{path}: {t:?}"
            );
        }
    }
}
