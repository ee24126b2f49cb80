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
        /// Mean episode length (steps).
        mean_steps: f64,
    }

    fn measure<X: Expert<Car> + ?Sized>(
        config: &CarConfig,
        expert: &mut X,
        episodes: u64,
    ) -> Tracking {
        let mut env = Car::from_config(config).unwrap();
        let (mut sum_d, mut sum_th, mut max_d, mut n, mut ends, mut ret) =
            (0.0, 0.0, 0.0f64, 0usize, 0, 0.0);
        let mut max_settled = 0.0f64;
        let mut steps = 0usize;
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
            steps += env.steps_taken();
        }
        Tracking {
            mean_abs_lateral: sum_d / n as f64,
            mean_abs_heading: sum_th / n as f64,
            max_abs_lateral: max_d,
            max_abs_lateral_settled: max_settled,
            reached_end: ends,
            mean_return: ret / episodes as f64,
            mean_steps: steps as f64 / episodes as f64,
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

    /// Where a [`StopAndGo`] driver is in its cycle.
    #[derive(Debug, Clone, Copy)]
    enum Phase {
        /// Driving as the expert for this many more periods.
        Go(usize),
        /// Braking until the car stands.
        Brake,
        /// Standing for this many more periods.
        Hold(usize),
    }

    /// Stanley steering and the expert's speed control for `go` periods, then full brake until
    /// the car stands, `pause` periods standing, and again. `go = 1, pause = 0` is the pulsing
    /// throttle of issue 31 (full throttle one period, full brake the next).
    struct StopAndGo {
        stanley: StanleyExpert,
        go: usize,
        pause: usize,
        phase: Phase,
    }

    impl Expert<Car> for StopAndGo {
        fn act(&mut self, env: &Car, obs: &[f32], action_out: &mut [f32]) {
            if env.steps_taken() == 0 {
                self.phase = Phase::Go(self.go);
            }
            self.stanley.act(env, obs, action_out);
            let standing = env.pose_after_delay()[3] == 0.0;
            self.phase = match self.phase {
                Phase::Go(0) | Phase::Brake if !standing => Phase::Brake,
                Phase::Go(0) | Phase::Brake => Phase::Hold(self.pause),
                other => other,
            };
            self.phase = match self.phase {
                Phase::Hold(0) => Phase::Go(self.go),
                other => other,
            };
            self.phase = match self.phase {
                Phase::Go(n) => Phase::Go(n - 1),
                Phase::Brake => {
                    action_out[0] = -1.0;
                    Phase::Brake
                }
                Phase::Hold(n) => {
                    action_out[0] = -1.0;
                    Phase::Hold(n - 1)
                }
            };
        }
    }

    /// Uniform random actions from a seeded RNG (the 0 of the normalized score).
    struct RandomDriver(rand_chacha::ChaCha8Rng);

    impl Expert<Car> for RandomDriver {
        fn act(&mut self, _env: &Car, _obs: &[f32], action_out: &mut [f32]) {
            use rand::Rng;
            for a in action_out.iter_mut() {
                *a = self.0.random_range(-1.0..=1.0);
            }
        }
    }

    /// The `[env]` of each shipped car config, by file name.
    fn shipped_car_configs() -> [(&'static str, CarConfig); 3] {
        #[derive(serde::Deserialize)]
        struct File {
            env: crate::EnvConfig,
        }
        [
            ("car.toml", include_str!("../../../configs/car.toml")),
            (
                "car-hardware.toml",
                include_str!("../../../configs/car-hardware.toml"),
            ),
            (
                "car-hardware-ii.toml",
                include_str!("../../../configs/car-hardware-ii.toml"),
            ),
        ]
        .map(|(name, text)| {
            let file: File = toml::from_str(text).unwrap_or_else(|e| panic!("{name}: {e}"));
            (name, file.env.car)
        })
    }

    #[test]
    fn arriving_late_stopping_and_going_or_leaving_the_track_scores_below_the_expert() {
        // Time counts: a driver that reaches the end later than the expert, at a constant
        // lower speed or stopping and going, loses at least half a nominal step's reward for
        // each step it is late (the reward charges one), and a car that stops or leaves the
        // track scores about as random actions do (normalized score about 0).
        const EPISODES: u64 = 5;
        for (name, config) in shipped_car_configs() {
            let env = Car::from_config(&config).unwrap();
            let periods = |seconds: f64| (seconds / env.params().dt_s).round() as usize;
            let expert = measure(&config, &mut StanleyExpert::for_env(&env), EPISODES);
            let random = measure(
                &config,
                &mut RandomDriver(rand::SeedableRng::seed_from_u64(7)),
                EPISODES,
            );
            let score = |t: &Tracking| {
                (t.mean_return - random.mean_return) / (expert.mean_return - random.mean_return)
            };
            let slow = |fraction| Variant {
                stanley: StanleyExpert::for_env(&env),
                speed_fraction: fraction,
                steer_off: false,
            };
            let stop_and_go = |go, pause| StopAndGo {
                stanley: StanleyExpert::for_env(&env),
                go,
                pause,
                phase: Phase::Go(go),
            };
            let mut drivers: Vec<(String, Box<dyn Expert<Car>>)> = Vec::new();
            for fraction in [0.9, 0.8, 2.0 / 3.0, 0.5] {
                drivers.push((format!("{fraction:.2} V_t"), Box::new(slow(fraction))));
            }
            for pause in [1, 2, 4] {
                let driver = stop_and_go(periods(3.0), pause);
                drivers.push((
                    format!("3 s driving, {pause}-period pauses"),
                    Box::new(driver),
                ));
            }
            drivers.push(("pulsing".into(), Box::new(stop_and_go(1, 0))));
            for (label, mut driver) in drivers {
                let t = measure(&config, driver.as_mut(), EPISODES);
                let late_steps = t.mean_steps - expert.mean_steps;
                let s = score(&t);
                eprintln!(
                    "{name}: {label}: score {s:.3}, return {:.1} against the expert's {:.1}, {:.1} steps against {:.1}",
                    t.mean_return, expert.mean_return, t.mean_steps, expert.mean_steps
                );
                assert!(late_steps > 0.0, "{name}: {label} is not late: {t:?}");
                assert!(
                    s < 1.0 && t.mean_return < expert.mean_return - 0.5 * late_steps,
                    "{name}: {label} returns {:.1} (score {s:.3}), {late_steps:.1} steps later than the expert's {:.1}: {t:?}",
                    t.mean_return,
                    expert.mean_return
                );
            }
            let stops = measure(&config, &mut slow(0.0), EPISODES);
            eprintln!("{name}: stops: score {:.3}", score(&stops));
            assert!(score(&stops) < 0.05, "{name}: stopping: {stops:?}");
            let off = Variant {
                steer_off: true,
                ..slow(1.0)
            };
            let off = measure(&config, &mut { off }, EPISODES);
            eprintln!("{name}: drives off: score {:.3}", score(&off));
            assert!(
                score(&off) < 0.05 && off.reached_end == 0,
                "{name}: driving off: {off:?}"
            );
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
                start_speed_mps: None,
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
