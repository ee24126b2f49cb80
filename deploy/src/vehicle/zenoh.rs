//! [`ZenohVehicle`]: a car on the network. Sensor readings arrive on `llpm/car/<id>/sensors`
//! (56-byte records, [`SensorReading`]); commands leave on `llpm/car/<id>/command` (48 bytes,
//! [`Command`]).

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Instant;

use llpm_transport::net::{BytesPublisher, NetSession, Subscription};

use super::inbox::Inbox;
use super::{Reading, Vehicle, Waker};
use crate::error::CarError;
use crate::error::WireError;
use crate::wire::{Command, SensorReading, SENSOR_BYTES};

/// A vehicle bridge reached over Zenoh.
pub struct ZenohVehicle {
    inbox: Arc<Inbox>,
    commands: BytesPublisher,
    _sensors: Subscription,
}

impl ZenohVehicle {
    /// Subscribes to car `id`'s sensors and declares its command publisher on `session`
    /// (scoped to run `car`); each valid reading wakes `waker`.
    ///
    /// # Errors
    /// [`CarError::Net`] if zenoh refuses a declaration.
    pub fn open(session: &NetSession, id: u32, waker: Arc<Waker>) -> Result<Self, CarError> {
        let inbox = Arc::new(Inbox::default());
        let shared = Arc::clone(&inbox);
        let dropped = format!("car {id}: dropped a sensor message");
        let sensors = session.subscribe_to(&format!("{id}/sensors"), move |payload| {
            let arrived = Instant::now();
            // A record is 56 bytes; anything else is refused before it is copied.
            let mut buf = [0u8; SENSOR_BYTES];
            let decoded = if payload.len() == SENSOR_BYTES {
                let mut at = 0;
                for slice in payload.slices() {
                    buf[at..at + slice.len()].copy_from_slice(slice);
                    at += slice.len();
                }
                SensorReading::from_bytes(&buf)
            } else {
                Err(WireError::Size {
                    message: "sensor reading",
                    got: payload.len(),
                    expected: SENSOR_BYTES,
                })
            };
            shared.offer(decoded, arrived, &waker, &dropped);
        })?;
        // A command is dropped rather than queued behind a stalled link: the loop keeps its
        // period, and the bridge's dead-man rule stops the vehicle when commands stop coming.
        let commands = session.dropping_publisher(&format!("{id}/command"))?;
        Ok(Self {
            inbox,
            commands,
            _sensors: sensors,
        })
    }
}

impl Vehicle for ZenohVehicle {
    fn poll(&mut self, _now: Instant) -> Option<Reading> {
        self.inbox
            .newest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take()
    }

    fn next_due(&self) -> Option<Instant> {
        None
    }

    fn send(&mut self, command: &Command) -> Result<(), CarError> {
        self.commands
            .put(&command.to_bytes())
            .map_err(|e| CarError::Vehicle(e.to_string()))
    }

    fn rejected(&self) -> u64 {
        self.inbox.rejected.load(Ordering::Relaxed)
    }
}
