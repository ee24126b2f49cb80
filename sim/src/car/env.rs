//! [`Car`]: kinematic bicycle (PythonRobotics) tracking a cubic-spline path.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::config::{CarConfig, CarParams, MAX_DELAY_STEPS};
use super::quality::DrivingQuality;
use super::spline::{wrap_angle, Projection, SampledPath};
use super::state_log::OBS_NAMES;
use super::tracking::PathTracker;
use crate::env::{check_state, Env};
use crate::error::{ActionError, ConfigError, StateError};
use crate::rng::{env_rng, reseed, standard_normal, symmetric_uniform};
use crate::spec::{names, ActionScaling, ActionSpace, EnvSpec, StepInfo, TerminationMeaning};

/// Largest progress factor of a step's reward: twice the nominal advance `V_t Δt`.
const MAX_PROGRESS: f64 = 2.0;

/// Car path tracking with the kinematic bicycle model of PythonRobotics' path-tracking
/// examples.
///
/// - State: rear-axle position `(x, y)` (m), heading `yaw` (rad), speed `v` (m/s). Per
///   sub-step of `Δt / substeps` (PythonRobotics' `State.update`, explicit Euler):
///   `x += v cos(yaw) dt; y += v sin(yaw) dt; yaw += v / L tan(δ) dt; v += a dt`, then
///   `v` is kept in `[0, v_max]`.
/// - Action `(a, δ)` normalised to `[−1, 1]` (values outside are **clipped**), scaled by
///   `max_accel_mps2` and `max_steer_rad`; then the configured bias is added, the actuation
///   delay applied, and the physical limits clip again.
/// - Observation `(V_t − v, θ_e, d_e, v)`: `θ_e = wrap(path_yaw − yaw)`, `d_e` the signed
///   lateral distance of the rear axle to the path (positive left of it), both at the
///   rear axle's projection onto the path; plus optional Gaussian sensor noise.
/// - Goal `s* = (0, 0, 0, V_t)`.
/// - Reward `exp(−cost) · progress − w_late (1 − min(progress, 1)) ∈ [−w_late, 2]`: tracking
///   quality per unit of path progress, less what the step fell short of the nominal advance,
///   with `cost = (d_e/d_ref)² + (θ_e/θ_ref)² + ((V_t − v)/V_t)² + w (a² + δ²)` (noise-free
///   errors, clipped normalised action), `progress = clamp(Δs / (V_t Δt), 0, 2)` the arc
///   length the rear axle's projection advanced this step over its nominal advance, and
///   `w_late = 1`. So the return is about `Σ exp(−cost)` per nominal step of path driven minus
///   `w_late` per period later than a car at `V_t` would have been: time counts. A step at
///   `V_t` that tracks well earns `exp(−cost) > 0`; a step stood still costs `w_late`
///   (stopping, or stopping and going, scores below driving on), and driving slowly pays both
///   the speed error and the lateness. Leaving the track also charges `w_late` for each step
///   left of the time limit, as if the car stood there until it: no step can cost more than
///   standing still, so ending early never scores better than staying on the track.
/// - Termination (= **failure**): `|d_e| > track_half_width_m`. Truncation: the rear axle
///   reaches the end of the path, or `max_episode_steps = ⌈1.5 L_path / (V_t Δt)⌉ + 20`.
/// - Reset: at the path start with lateral offset `U(±reset_lateral_m)`, heading error
///   `U(±reset_heading_rad)`, speed `U(0, V_t)` (or `start_speed_mps` when set).
/// - Full state: `x, y, yaw, v, step, path_index` then the delayed actions `(a, δ)` oldest
///   first (`2 × delay_steps` entries), then with `delay_s` the previous applied command.
#[derive(Debug, Clone)]
pub struct Car {
    spec: EnvSpec,
    params: CarParams,
    config: CarConfig,
    tracker: PathTracker,
    pose: [f64; 4],
    steps: usize,
    proj: Projection,
    delay: [[f64; 2]; MAX_DELAY_STEPS],
    /// Sub-steps of `delay_s`, and the command applied in the previous period (which acts
    /// for those sub-steps of the next).
    lag_substeps: usize,
    previous: [f64; 2],
    rng: ChaCha8Rng,
}

impl Car {
    /// Builds the env a [`CarConfig`] describes.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config.
    pub fn from_config(config: &CarConfig) -> Result<Self, ConfigError> {
        let tracker = PathTracker::new(config)?;
        let params = CarParams::from_config(config);
        let path = tracker.path();
        let max_episode_steps =
            (1.5 * path.length() / (params.target_speed_mps * params.dt_s)).ceil() as usize + 20;
        let mut state_names = names(&["x", "y", "yaw", "v", "step", "path_index"]);
        for k in 0..config.delay_steps {
            state_names.push(format!("delayed_accel_{k}"));
            state_names.push(format!("delayed_steer_{k}"));
        }
        let lag_substeps = config.delay_substeps();
        if lag_substeps > 0 {
            state_names.push("previous_accel".into());
            state_names.push("previous_steer".into());
        }
        let spec = EnvSpec {
            name: "car".into(),
            obs_names: names(&OBS_NAMES),
            state_names,
            action_names: names(&["accel", "steer"]),
            action_space: ActionSpace::Continuous {
                low: vec![-1.0; 2],
                high: vec![1.0; 2],
            },
            action_scaling: vec![
                ActionScaling::new("acceleration", "m/s^2", 0.0, params.max_accel_mps2),
                ActionScaling::new("steering angle", "rad", 0.0, params.max_steer_rad),
            ],
            dt_s: params.dt_s,
            max_episode_steps,
            goal_obs: vec![0.0, 0.0, 0.0, params.target_speed_mps as f32],
            landscape_dims: (2, 1), // lateral_error, heading_error
            termination: TerminationMeaning::Failure,
        };
        let (x0, y0, yaw0) = path.pose(0);
        let mut car = Self {
            spec,
            params,
            config: config.clone(),
            tracker,
            pose: [x0, y0, yaw0, 0.0],
            steps: 0,
            proj: Projection {
                index: 0,
                s: 0.0,
                lateral: 0.0,
                yaw: yaw0,
                curvature: 0.0,
            },
            delay: [[0.0; 2]; MAX_DELAY_STEPS],
            lag_substeps,
            previous: [0.0; 2],
            rng: env_rng(0),
        };
        car.update_projection();
        Ok(car)
    }

    /// The parameters in use.
    pub fn params(&self) -> &CarParams {
        &self.params
    }

    /// The config the env was built from.
    pub fn config(&self) -> &CarConfig {
        &self.config
    }

    /// The sampled target path.
    pub fn path(&self) -> &SampledPath {
        self.tracker.path()
    }

    /// The path tracker the observation comes from.
    pub fn tracker(&self) -> &PathTracker {
        &self.tracker
    }

    /// Steps taken in the current episode.
    pub fn steps_taken(&self) -> usize {
        self.steps
    }

    /// Rear-axle pose and speed `[x, y, yaw, v]`.
    pub fn pose(&self) -> [f64; 4] {
        self.pose
    }

    /// Noise-free tracking errors at the rear axle: `(θ_e, d_e)`.
    pub fn errors(&self) -> (f64, f64) {
        (wrap_angle(self.proj.yaw - self.pose[2]), self.proj.lateral)
    }

    /// The noise-free features `(V_t − v, θ_e, d_e, v)` of the current state (the observation
    /// without sensor noise, in f64).
    pub fn features(&self) -> [f64; 4] {
        self.clean_obs()
    }

    /// Whether the rear axle is at the end of the path (the truncation of a finished drive).
    pub fn at_path_end(&self) -> bool {
        self.tracker.at_end(&self.proj)
    }

    /// The command `[accel (m/s²), steer (rad)]` a normalised action asks for: clipped to
    /// `[−1, 1]` and scaled by the limits (before the actuator biases).
    pub fn command_of(&self, action: &[f32]) -> [f64; 2] {
        let p = &self.params;
        [
            f64::from(action[0]).clamp(-1.0, 1.0) * p.max_accel_mps2,
            f64::from(action[1]).clamp(-1.0, 1.0) * p.max_steer_rad,
        ]
    }

    /// An empty [`DrivingQuality`] for this car's `Δt` and command limits.
    pub fn driving_quality(&self) -> DrivingQuality {
        let p = &self.params;
        DrivingQuality::new(p.dt_s, [p.max_accel_mps2, p.max_steer_rad])
    }

    /// Projection of the **front** axle onto the path (what a Stanley controller uses).
    pub fn front_axle_projection(&self) -> Projection {
        self.front_axle_projection_of(&self.pose)
    }

    /// Projection of the front axle of a car at rear-axle pose `pose = [x, y, yaw, v]`, searched
    /// near the current path progress.
    pub fn front_axle_projection_of(&self, pose: &[f64; 4]) -> Projection {
        let [x, y, yaw, _] = *pose;
        let l = self.params.wheelbase_m;
        let (path, window) = (self.tracker.path(), self.tracker.window());
        let rear = path.project(x, y, self.tracker.hint(), window);
        let ahead = (l / self.params.path_ds_m).round() as usize;
        path.project(
            x + l * yaw.cos(),
            y + l * yaw.sin(),
            rear.index + ahead,
            window,
        )
    }

    /// The pose `[x, y, yaw, v]` once the actions already queued by the actuation delay have
    /// been applied (the current pose without delay): what a delay-compensating controller
    /// steers from (the sub-period `delay_s` is not accounted for). Allocation free.
    pub fn pose_after_delay(&self) -> [f64; 4] {
        let mut pose = self.pose;
        for applied in &self.delay[..self.config.delay_steps] {
            self.integrate(&mut pose, *applied);
        }
        pose
    }

    /// One control period of the bicycle model from `pose` with actuator commands
    /// `[a, δ]` (physical units, before the limits).
    fn integrate(&self, pose: &mut [f64; 4], applied: [f64; 2]) {
        self.integrate_substeps(pose, applied, self.params.substeps);
    }

    /// `n` sub-steps of the bicycle model.
    fn integrate_substeps(&self, pose: &mut [f64; 4], applied: [f64; 2], n: usize) {
        let p = &self.params;
        let accel = applied[0].clamp(-p.max_accel_mps2, p.max_accel_mps2);
        let steer = applied[1].clamp(-p.max_steer_rad, p.max_steer_rad);
        let h = p.dt_s / p.substeps as f64;
        let [mut x, mut y, mut yaw, mut v] = *pose;
        for _ in 0..n {
            x += v * yaw.cos() * h;
            y += v * yaw.sin() * h;
            yaw += v / p.wheelbase_m * steer.tan() * h;
            yaw = wrap_angle(yaw);
            v = (v + accel * h).clamp(0.0, p.max_speed_mps);
        }
        *pose = [x, y, yaw, v];
    }

    fn update_projection(&mut self) {
        self.proj = self.tracker.track(self.pose[0], self.pose[1]);
    }

    /// The noise-free observation `(V_t − v, θ_e, d_e, v)`.
    fn clean_obs(&self) -> [f64; 4] {
        self.tracker.features(&self.proj, &self.pose)
    }

    /// Writes the observation with the configured sensor noise.
    fn write_noisy_obs(&mut self, obs_out: &mut [f32]) {
        let o: &mut [f32; 4] = obs_out.try_into().expect("Car obs_out must have 4 entries");
        let mut obs = self.clean_obs();
        for (c, &std) in obs.iter_mut().zip(&self.config.obs_noise_std) {
            if std > 0.0 {
                *c += std * standard_normal(&mut self.rng);
            }
        }
        *o = obs.map(|c| c as f32);
    }

    /// The reward of a step that advanced the projection by `ds` metres (see the type's doc).
    fn reward(&self, action: [f64; 2], ds: f64) -> f64 {
        let p = &self.params;
        let progress = (ds / (p.target_speed_mps * p.dt_s)).clamp(0.0, MAX_PROGRESS);
        let late = p.reward_late_weight * (1.0 - progress.min(1.0));
        let (theta_e, d_e) = self.errors();
        let speed = (p.target_speed_mps - self.pose[3]) / p.target_speed_mps;
        let cost = (d_e / p.reward_lateral_m).powi(2)
            + (theta_e / p.reward_heading_rad).powi(2)
            + speed * speed
            + p.reward_action_weight * (action[0] * action[0] + action[1] * action[1]);
        (-cost).exp() * progress - late
    }
}

impl Env for Car {
    fn spec(&self) -> &EnvSpec {
        &self.spec
    }

    fn reset(&mut self, seed: Option<u64>, obs_out: &mut [f32]) {
        reseed(&mut self.rng, seed);
        let p = &self.params;
        let lateral = symmetric_uniform(&mut self.rng, p.reset_lateral_m);
        let heading = symmetric_uniform(&mut self.rng, p.reset_heading_rad);
        let drawn = p.target_speed_mps * self.rng.random::<f64>();
        let v = self.config.start_speed_mps.unwrap_or(drawn);
        let (x0, y0, yaw0) = self.tracker.path().pose(0);
        self.pose = [
            x0 - lateral * yaw0.sin(),
            y0 + lateral * yaw0.cos(),
            wrap_angle(yaw0 + heading),
            v,
        ];
        self.steps = 0;
        self.tracker.set_hint(0);
        self.delay = [[0.0; 2]; MAX_DELAY_STEPS];
        self.previous = [0.0; 2];
        self.update_projection();
        self.write_noisy_obs(obs_out);
    }

    fn step(&mut self, action: &[f32], obs_out: &mut [f32]) -> Result<StepInfo, ActionError> {
        self.spec.action_space.check(action)?;
        let u = [
            f64::from(action[0]).clamp(-1.0, 1.0),
            f64::from(action[1]).clamp(-1.0, 1.0),
        ];
        let p = &self.params;
        let commanded = [
            u[0] * p.max_accel_mps2 + self.config.accel_bias_mps2,
            u[1] * p.max_steer_rad + self.config.steer_bias_rad,
        ];
        let k = self.config.delay_steps;
        let applied = if k == 0 {
            commanded
        } else {
            let oldest = self.delay[0];
            self.delay.copy_within(1..k, 0);
            self.delay[k - 1] = commanded;
            oldest
        };
        let mut pose = self.pose;
        let s_before = self.proj.s;
        let lag = self.lag_substeps;
        if lag > 0 {
            self.integrate_substeps(&mut pose, self.previous, lag);
            self.integrate_substeps(&mut pose, applied, self.params.substeps - lag);
            self.previous = applied;
        } else {
            self.integrate(&mut pose, applied);
        }
        self.pose = pose;
        self.steps += 1;
        self.update_projection();
        let terminated = self.proj.lateral.abs() > self.params.track_half_width_m;
        let at_end = self.tracker.at_end(&self.proj);
        let truncated = at_end || self.steps >= self.spec.max_episode_steps;
        let mut task_reward = self.reward(u, self.proj.s - s_before);
        if terminated {
            // Off the track the car never arrives: the rest of the time limit counts as
            // standing still, so that leaving the track never beats staying on it.
            let rest = self.spec.max_episode_steps.saturating_sub(self.steps);
            task_reward -= self.params.reward_late_weight * rest as f64;
        }
        let task_reward = task_reward as f32;
        self.write_noisy_obs(obs_out);
        Ok(StepInfo {
            task_reward,
            terminated,
            truncated,
        })
    }

    fn observe_into(&self, obs_out: &mut [f32]) {
        let o: &mut [f32; 4] = obs_out.try_into().expect("Car obs_out must have 4 entries");
        *o = self.clean_obs().map(|c| c as f32);
    }

    fn state_into(&self, out: &mut [f64]) {
        assert_eq!(out.len(), self.spec.state_dim(), "Car state length");
        out[..4].copy_from_slice(&self.pose);
        out[4] = self.steps as f64;
        out[5] = self.tracker.hint() as f64;
        for k in 0..self.config.delay_steps {
            out[6 + 2 * k] = self.delay[k][0];
            out[7 + 2 * k] = self.delay[k][1];
        }
        if self.lag_substeps > 0 {
            let at = 6 + 2 * self.config.delay_steps;
            out[at..at + 2].copy_from_slice(&self.previous);
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), StateError> {
        check_state(&self.spec, state)?;
        for (i, max) in [
            (4, f64::INFINITY),
            (5, (self.tracker.path().len() - 1) as f64),
        ] {
            let v = state[i];
            if v < 0.0 || v.fract() != 0.0 || v > max {
                return Err(StateError::Value {
                    name: self.spec.state_names[i].clone(),
                    value: v,
                    expected: "a non-negative integer (path_index below the path's sample count)",
                });
            }
        }
        self.pose.copy_from_slice(&state[..4]);
        self.steps = state[4] as usize;
        self.tracker.set_hint(state[5] as usize);
        for k in 0..self.config.delay_steps {
            self.delay[k] = [state[6 + 2 * k], state[7 + 2 * k]];
        }
        if self.lag_substeps > 0 {
            let at = 6 + 2 * self.config.delay_steps;
            self.previous = [state[at], state[at + 1]];
        }
        self.update_projection();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landscape_is_drawn_over_lateral_and_heading_error() {
        let env = Car::from_config(&CarConfig::default()).unwrap();
        assert_eq!(
            env.spec().landscape_names(),
            ("lateral_error", "heading_error")
        );
    }

    fn hardware(delay_s: f64) -> CarConfig {
        CarConfig {
            params: crate::car::CarParamSet::Hardware,
            path: crate::car::PathName::PathI,
            delay_s,
            ..CarConfig::default()
        }
    }

    #[test]
    fn a_sub_period_delay_keeps_the_previous_command_for_its_sub_steps() {
        let mut obs = [0f32; 4];
        let mut speeds = Vec::new();
        for delay_s in [0.0, 0.2] {
            let mut car = Car::from_config(&hardware(delay_s)).unwrap();
            car.reset(Some(3), &mut obs);
            let mut state = vec![0.0; car.spec().state_dim()];
            car.state_into(&mut state);
            state[3] = 0.0; // at rest
            car.set_state(&state).unwrap();
            let v = |car: &Car| car.pose()[3];
            car.step(&[1.0, 0.0], &mut obs).unwrap();
            let first = v(&car);
            car.step(&[1.0, 0.0], &mut obs).unwrap();
            speeds.push((first, v(&car) - first));
        }
        // Full throttle 0.5 m/s² over Δt = 0.5 s: 0.25 m/s a period; with 0.2 s of delay the
        // first period accelerates for 0.3 s only, the second for all of it.
        assert!((speeds[0].0 - 0.25).abs() < 1e-12, "{speeds:?}");
        assert!((speeds[1].0 - 0.15).abs() < 1e-12, "{speeds:?}");
        assert!((speeds[1].1 - 0.25).abs() < 1e-12, "{speeds:?}");
    }

    #[test]
    fn the_previous_command_is_part_of_the_state() {
        let mut obs = [0f32; 4];
        let mut car = Car::from_config(&hardware(0.1)).unwrap();
        assert_eq!(
            car.spec().state_names[6..],
            ["previous_accel", "previous_steer"]
        );
        car.reset(Some(1), &mut obs);
        car.step(&[0.5, -0.2], &mut obs).unwrap();
        let mut state = vec![0.0; car.spec().state_dim()];
        car.state_into(&mut state);
        assert!(
            (state[6] - 0.25).abs() < 1e-6 && (state[7] + 0.09).abs() < 1e-6,
            "{state:?}"
        );
        let mut twin = Car::from_config(&hardware(0.1)).unwrap();
        twin.reset(Some(9), &mut obs);
        twin.set_state(&state).unwrap();
        let (mut a, mut b) = ([0f32; 4], [0f32; 4]);
        car.step(&[-0.3, 0.4], &mut a).unwrap();
        twin.step(&[-0.3, 0.4], &mut b).unwrap();
        assert_eq!(car.pose(), twin.pose());
    }

    #[test]
    fn a_step_stood_still_costs_the_late_weight_and_a_start_speed_can_be_set() {
        let mut obs = [0f32; 4];
        let config = CarConfig {
            start_speed_mps: Some(0.0),
            ..hardware(0.0)
        };
        let mut car = Car::from_config(&config).unwrap();
        car.reset(Some(4), &mut obs);
        assert_eq!((car.pose()[3], obs[3]), (0.0, 0.0));
        // Braking at rest: no progress, so the step earns −w_late.
        let info = car.step(&[-1.0, 0.0], &mut obs).unwrap();
        assert_eq!(
            f64::from(info.task_reward),
            -car.params().reward_late_weight
        );
        // Same offsets as a random start speed: only the speed differs.
        let mut random = Car::from_config(&hardware(0.0)).unwrap();
        random.reset(Some(4), &mut obs);
        car.reset(Some(4), &mut obs);
        assert_eq!(car.pose()[..3], random.pose()[..3]);
        assert!(random.pose()[3] > 0.0);
        let bad = CarConfig {
            start_speed_mps: Some(-0.1),
            ..hardware(0.0)
        };
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("start_speed_mps"));
    }

    #[test]
    fn a_delay_off_the_sub_step_grid_or_of_a_period_is_refused() {
        for bad in [0.05, 0.5, -0.1, f64::NAN] {
            let err = hardware(bad).validate().unwrap_err().to_string();
            assert!(err.contains("car.delay_s"), "{bad}: {err}");
        }
        assert!(hardware(0.4).validate().is_ok());
    }
}
