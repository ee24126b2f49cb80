//! The vehicle behind one trait: [`Vehicle`] hands the runtime sensor readings and takes its
//! commands. [`SimVehicle`] is the car model with the hardware parameters and the sim-to-real
//! gap; [`ZenohVehicle`] is a bridge on the network speaking llpm's records
//! (`tools/car_bridge.py`, a microcontroller gateway); [`Ros2Vehicle`] is a ROS 2 robot on
//! rmw_zenoh, reached without a bridge.

mod inbox;
pub mod rmw_zenoh;
mod ros2;
pub mod ros2_msgs;
mod sim;
mod zenoh;

pub use self::zenoh::ZenohVehicle;
pub use ros2::{reading_of, Ros2Names, Ros2Topic, Ros2Vehicle, Ros2VehicleConfig};
pub use sim::{SimVehicle, SimVehicleConfig};

use std::sync::{Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::error::CarError;
use crate::wire::{Command, SensorReading};

/// A sensor reading and when it reached this process.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// The reading.
    pub sensors: SensorReading,
    /// When it arrived (or, for the simulated car, when it was due).
    pub arrived: Instant,
}

/// A car the runtime drives.
pub trait Vehicle: Send {
    /// The newest reading newer than any returned before, if one has arrived; never blocks.
    fn poll(&mut self, now: Instant) -> Option<Reading>;

    /// When the next reading is due, for a vehicle that makes its own (the simulated car);
    /// `None` for one whose readings arrive on their own and wake the [`Waker`].
    fn next_due(&self) -> Option<Instant>;

    /// Sends one command.
    ///
    /// # Errors
    /// [`CarError::Vehicle`] if it cannot be delivered.
    fn send(&mut self, command: &Command) -> Result<(), CarError>;

    /// Malformed messages received and dropped so far.
    fn rejected(&self) -> u64 {
        0
    }
}

/// Wakes the control loop when something arrives: a reading, a control word, a policy.
#[derive(Debug, Default)]
pub struct Waker {
    events: Mutex<u64>,
    cond: Condvar,
}

impl Waker {
    /// Counts one event and wakes the waiting loop.
    pub fn notify(&self) {
        let mut events = self.events.lock().unwrap_or_else(|e| e.into_inner());
        *events = events.wrapping_add(1);
        self.cond.notify_all();
    }

    /// Events counted so far.
    pub fn events(&self) -> u64 {
        *self.events.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Waits until the count differs from `seen` or `deadline` passes; returns the count.
    pub fn wait_until(&self, seen: u64, deadline: Instant) -> u64 {
        let mut events = self.events.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if *events != seen {
                return *events;
            }
            let now = Instant::now();
            if now >= deadline {
                return *events;
            }
            let wait = (deadline - now).min(Duration::from_secs(1));
            events = self
                .cond
                .wait_timeout(events, wait)
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }
}
