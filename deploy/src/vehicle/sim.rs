//! [`SimVehicle`]: the simulator's car as a vehicle, paced by the wall clock: one reading per
//! control period, with pose noise on top of the env's actuation delay and biases.

use std::time::{Duration, Instant};

use llpm_sim::car::{Car, CarConfig, CarParams};
use llpm_sim::Env;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Reading, Vehicle};
use crate::error::CarError;
use crate::wire::{Command, SensorReading};

/// `[car.sim]`: the simulated vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimVehicleConfig {
    /// Seeds the start pose (the env's reset) and the sensor noise.
    pub seed: u64,
    /// Standard deviation of Gaussian noise on each reading `(x [m], y [m], yaw [rad],
    /// v [m/s])`. The env's actuation delay and biases come from `[env.car]`.
    pub pose_noise_std: [f64; 4],
    /// Test fault: after this many readings the sensors go silent (sensor loss).
    pub sensor_loss_after: Option<u64>,
}

impl Default for SimVehicleConfig {
    fn default() -> Self {
        Self {
            seed: 0,
            pose_noise_std: [0.0; 4],
            sensor_loss_after: None,
        }
    }
}

/// The simulated car. Each period it applies the last command for one control period `Δt`
/// of the model (whatever the wall period: a shorter one runs faster than real time) and
/// takes a reading.
pub struct SimVehicle {
    car: Car,
    params: CarParams,
    config: SimVehicleConfig,
    rng: ChaCha8Rng,
    period: Duration,
    next_due: Instant,
    seq: u64,
    action: [f32; 2],
    obs: [f32; 4],
}

impl SimVehicle {
    /// A car built from `[env.car]` at a reset seeded by `config.seed`, taking its first
    /// reading now and one every `period` after.
    ///
    /// # Errors
    /// [`CarError::Config`] for an invalid `[env.car]` or noise.
    pub fn new(
        car_config: &CarConfig,
        config: SimVehicleConfig,
        period: Duration,
    ) -> Result<Self, CarError> {
        if config
            .pose_noise_std
            .iter()
            .any(|s| !(s.is_finite() && *s >= 0.0))
        {
            return Err(CarError::Config(format!(
                "car.sim.pose_noise_std = {:?}: expected finite values >= 0",
                config.pose_noise_std
            )));
        }
        let mut car = Car::from_config(car_config).map_err(|e| CarError::Config(e.to_string()))?;
        let mut obs = [0f32; 4];
        car.reset(Some(config.seed), &mut obs);
        Ok(Self {
            params: car.params().clone(),
            car,
            rng: ChaCha8Rng::seed_from_u64(config.seed ^ 0x5eed_ca75),
            config,
            period,
            next_due: Instant::now(),
            seq: 0,
            action: [0.0; 2],
            obs,
        })
    }

    /// The true pose `[x, y, yaw, v]` (no noise).
    pub fn pose(&self) -> [f64; 4] {
        self.car.pose()
    }
}

impl Vehicle for SimVehicle {
    fn poll(&mut self, now: Instant) -> Option<Reading> {
        if now < self.next_due {
            return None;
        }
        if self.config.sensor_loss_after.is_some_and(|n| self.seq >= n) {
            self.next_due = now + self.period;
            return None;
        }
        let arrived = self.next_due;
        self.next_due += self.period;
        if self.seq > 0 {
            // The actions are clipped to [-1, 1] by the checks above; the env cannot refuse them.
            let _ = self.car.step(&self.action, &mut self.obs);
        }
        let mut pose = self.car.pose();
        for (p, &std) in pose.iter_mut().zip(&self.config.pose_noise_std) {
            if std > 0.0 {
                *p += std * llpm_sim::standard_normal(&mut self.rng);
            }
        }
        pose[3] = pose[3].max(0.0);
        let reading = SensorReading {
            seq: self.seq,
            stamp_ns: llpm_transport::record::now_ns(),
            pose,
        };
        self.seq += 1;
        Some(Reading {
            sensors: reading,
            arrived,
        })
    }

    fn next_due(&self) -> Option<Instant> {
        Some(self.next_due)
    }

    fn send(&mut self, command: &Command) -> Result<(), CarError> {
        let p = &self.params;
        self.action = if command.is_stop() {
            [-1.0, 0.0]
        } else {
            [
                (command.accel_mps2 / p.max_accel_mps2).clamp(-1.0, 1.0) as f32,
                (command.steer_rad / p.max_steer_rad).clamp(-1.0, 1.0) as f32,
            ]
        };
        Ok(())
    }
}
