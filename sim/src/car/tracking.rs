//! [`PathTracker`]: a car's pose against the target path — the projection of the rear axle
//! and the policy's features `(V_t − v, θ_e, d_e, v)`. The simulator and the robot-car runtime
//! (`llpm car`) both observe through it, so a policy sees the same features on either.

use super::config::{CarConfig, CarParams};
use super::spline::{wrap_angle, Projection, SampledPath};
use crate::error::ConfigError;

/// The target path of a car, and where along it the car was last seen.
#[derive(Debug, Clone)]
pub struct PathTracker {
    path: SampledPath,
    /// Samples searched either side of the last projection.
    window: usize,
    /// Index of the last projection: the search starts there.
    hint: usize,
    target_speed_mps: f64,
    path_ds_m: f64,
}

impl PathTracker {
    /// The tracker of the path and parameters `config` selects, at the path's start.
    ///
    /// # Errors
    /// [`ConfigError`] for an invalid config or path.
    pub fn new(config: &CarConfig) -> Result<Self, ConfigError> {
        config.validate()?;
        let params = CarParams::from_config(config);
        let path = SampledPath::new(&config.path.spline()?, params.path_ds_m);
        // Far enough to follow one control period of travel at top speed, plus a wheelbase.
        let window = ((params.max_speed_mps * params.dt_s + params.wheelbase_m) * 1.5
            / params.path_ds_m)
            .ceil() as usize
            + 5;
        Ok(Self {
            path,
            window,
            hint: 0,
            target_speed_mps: params.target_speed_mps,
            path_ds_m: params.path_ds_m,
        })
    }

    /// The sampled target path.
    pub fn path(&self) -> &SampledPath {
        &self.path
    }

    /// Samples searched either side of the last projection.
    pub fn window(&self) -> usize {
        self.window
    }

    /// Index of the path sample the car was last projected onto.
    pub fn hint(&self) -> usize {
        self.hint
    }

    /// Sets where the next search starts (a restored state); clamped to the path.
    pub fn set_hint(&mut self, hint: usize) {
        self.hint = hint.min(self.path.len().saturating_sub(1));
    }

    /// Projects the rear axle at `(x, y)` onto the path near the last projection, and
    /// remembers where.
    pub fn track(&mut self, x: f64, y: f64) -> Projection {
        let proj = self.path.project(x, y, self.hint, self.window);
        self.hint = proj.index;
        proj
    }

    /// The features `(V_t − v, θ_e, d_e, v)` of rear-axle pose `[x, y, yaw, v]` at its
    /// projection `proj`: `θ_e = wrap(path_yaw − yaw)`, `d_e` positive left of the path.
    pub fn features(&self, proj: &Projection, pose: &[f64; 4]) -> [f64; 4] {
        let v = pose[3];
        [
            self.target_speed_mps - v,
            wrap_angle(proj.yaw - pose[2]),
            proj.lateral,
            v,
        ]
    }

    /// Whether a projection is at the end of the path (within one sample of it).
    pub fn at_end(&self, proj: &Projection) -> bool {
        proj.s >= self.path.length() - self.path_ds_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::car::{Car, CarParamSet, PathName};
    use crate::env::Env;

    #[test]
    fn tracker_features_are_the_simulators_observation() {
        let config = CarConfig {
            params: CarParamSet::Hardware,
            path: PathName::PathIi,
            ..CarConfig::default()
        };
        let mut car = Car::from_config(&config).unwrap();
        let mut tracker = PathTracker::new(&config).unwrap();
        let mut obs = [0f32; 4];
        car.reset(Some(5), &mut obs);
        for step in 0..40 {
            let action = [
                0.3 * (step as f32 * 0.2).sin(),
                0.4 * (step as f32 * 0.13).cos(),
            ];
            car.step(&action, &mut obs).unwrap();
            let pose = car.pose();
            let proj = tracker.track(pose[0], pose[1]);
            let features = tracker.features(&proj, &pose).map(|f| f as f32);
            let mut clean = [0f32; 4];
            car.observe_into(&mut clean);
            assert_eq!(features, clean, "step {step}");
        }
    }
}
