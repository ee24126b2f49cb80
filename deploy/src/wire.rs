//! The car's Zenoh payloads: [`SensorReading`] (vehicle → runtime) and [`Command`]
//! (runtime → vehicle), fixed-size little-endian records; [`Control`] (operator → car), a word;
//! and the keys they travel on. docs/architecture.md, "The robot car", has the byte tables.

use crate::error::WireError;

/// Magic of a sensor reading: the bytes `"LLCS"`.
pub const SENSOR_MAGIC: [u8; 4] = *b"LLCS";
/// Magic of a command: the bytes `"LLCC"`.
pub const COMMAND_MAGIC: [u8; 4] = *b"LLCC";
/// Format version of both records.
pub const CAR_WIRE_FORMAT: u32 = 1;
/// Bytes of an encoded [`SensorReading`].
pub const SENSOR_BYTES: usize = 4 + 4 + 8 + 8 + 4 * 8;
/// Bytes of an encoded [`Command`].
pub const COMMAND_BYTES: usize = 4 + 4 + 8 + 8 + 2 * 8 + 4 + 4;
/// [`Command::flags`] bit: brake to a standstill with the wheels straight; accel and steer are
/// to be ignored.
pub const FLAG_STOP: u32 = 1;
/// Largest control message read (the words are shorter; anything longer is refused unread).
pub const MAX_CONTROL_BYTES: usize = 64;

/// The keys of car `id`: `llpm/car/<id>/<channel>`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CarKeys {
    /// Signed policies in (`llpm push`, `llpm train --push-to`).
    pub policy: String,
    /// Policy acknowledgements, stops and resumes out (JSON).
    pub status: String,
    /// One JSON record per control cycle out.
    pub telemetry: String,
    /// Sensor readings in (from the vehicle bridge).
    pub sensors: String,
    /// Commands out (to the vehicle bridge).
    pub command: String,
    /// `estop` / `resume` in.
    pub control: String,
}

impl CarKeys {
    /// The keys of car `id`.
    pub fn new(id: u32) -> Self {
        let key = |channel: &str| format!("llpm/car/{id}/{channel}");
        Self {
            policy: key("policy"),
            status: key("status"),
            telemetry: key("telemetry"),
            sensors: key("sensors"),
            command: key("command"),
            control: key("control"),
        }
    }
}

/// One sample of the car's pose sensors (motion capture, odometry, a fused estimate).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorReading {
    /// Counts readings from 0; a reading not newer than the last one used is ignored.
    pub seq: u64,
    /// When the sample was taken, ns since the UNIX epoch (the vehicle's clock; logged only).
    pub stamp_ns: u64,
    /// Rear-axle position `x, y` (m), heading `yaw` (rad), speed `v` (m/s).
    pub pose: [f64; 4],
}

impl SensorReading {
    /// The 56-byte record.
    pub fn to_bytes(&self) -> [u8; SENSOR_BYTES] {
        let mut out = [0u8; SENSOR_BYTES];
        let mut w = Put(&mut out, 0);
        w.put(&SENSOR_MAGIC);
        w.put(&CAR_WIRE_FORMAT.to_le_bytes());
        w.put(&self.seq.to_le_bytes());
        w.put(&self.stamp_ns.to_le_bytes());
        for v in self.pose {
            w.put(&v.to_le_bytes());
        }
        out
    }

    /// Decodes [`Self::to_bytes`], refusing any other size, magic or format, and a pose that is
    /// not finite or a negative speed.
    ///
    /// # Errors
    /// [`WireError`] naming the field.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Take::new(bytes, SENSOR_BYTES, "sensor reading", SENSOR_MAGIC)?;
        let seq = r.u64();
        let stamp_ns = r.u64();
        let pose = [r.f64(), r.f64(), r.f64(), r.f64()];
        for (value, field) in pose.iter().zip(["x", "y", "yaw", "v"]) {
            if !value.is_finite() {
                return Err(WireError::Value {
                    message: "sensor reading",
                    field,
                    value: *value,
                    expected: "a finite number",
                });
            }
        }
        if pose[3] < 0.0 {
            return Err(WireError::Value {
                message: "sensor reading",
                field: "v",
                value: pose[3],
                expected: "a speed >= 0",
            });
        }
        Ok(Self {
            seq,
            stamp_ns,
            pose,
        })
    }
}

/// What the runtime tells the vehicle each cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// The runtime's cycle number.
    pub seq: u64,
    /// The [`SensorReading::seq`] this command answers (the last one seen, for a stop sent
    /// without fresh data).
    pub sensor_seq: u64,
    /// Commanded acceleration (m/s²), within the car's limit.
    pub accel_mps2: f64,
    /// Commanded steering angle (rad), within the car's limit.
    pub steer_rad: f64,
    /// [`FLAG_STOP`] or 0.
    pub flags: u32,
}

impl Command {
    /// Whether this is a safe stop.
    pub fn is_stop(&self) -> bool {
        self.flags & FLAG_STOP != 0
    }

    /// The 48-byte record.
    pub fn to_bytes(&self) -> [u8; COMMAND_BYTES] {
        let mut out = [0u8; COMMAND_BYTES];
        let mut w = Put(&mut out, 0);
        w.put(&COMMAND_MAGIC);
        w.put(&CAR_WIRE_FORMAT.to_le_bytes());
        w.put(&self.seq.to_le_bytes());
        w.put(&self.sensor_seq.to_le_bytes());
        w.put(&self.accel_mps2.to_le_bytes());
        w.put(&self.steer_rad.to_le_bytes());
        w.put(&self.flags.to_le_bytes());
        w.put(&0u32.to_le_bytes());
        out
    }

    /// Decodes [`Self::to_bytes`] (for bridges written in Rust, and the tests).
    ///
    /// # Errors
    /// [`WireError`] naming the field.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, WireError> {
        let mut r = Take::new(bytes, COMMAND_BYTES, "command", COMMAND_MAGIC)?;
        let cmd = Self {
            seq: r.u64(),
            sensor_seq: r.u64(),
            accel_mps2: r.f64(),
            steer_rad: r.f64(),
            flags: r.u32(),
        };
        for (value, field) in [(cmd.accel_mps2, "accel"), (cmd.steer_rad, "steer")] {
            if !value.is_finite() {
                return Err(WireError::Value {
                    message: "command",
                    field,
                    value,
                    expected: "a finite number",
                });
            }
        }
        Ok(cmd)
    }
}

/// An operator's word to the car on `llpm/car/<id>/control`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Control {
    /// Stop now, and stay stopped until [`Control::Resume`].
    EStop,
    /// Drive again after a stop (refused while the cause of the stop persists).
    Resume,
}

impl Control {
    /// The word on the wire.
    pub fn as_str(self) -> &'static str {
        match self {
            Control::EStop => "estop",
            Control::Resume => "resume",
        }
    }

    /// Parses `estop` or `resume` (surrounding whitespace allowed).
    ///
    /// # Errors
    /// [`WireError::Control`] for anything else.
    pub fn parse(bytes: &[u8]) -> Result<Self, WireError> {
        let bad = || WireError::Control {
            got: String::from_utf8_lossy(&bytes[..bytes.len().min(MAX_CONTROL_BYTES)]).into_owned(),
        };
        if bytes.len() > MAX_CONTROL_BYTES {
            return Err(bad());
        }
        match std::str::from_utf8(bytes).map(str::trim) {
            Ok("estop") => Ok(Control::EStop),
            Ok("resume") => Ok(Control::Resume),
            _ => Err(bad()),
        }
    }
}

pub(crate) struct Put<'a>(pub(crate) &'a mut [u8], pub(crate) usize);

impl Put<'_> {
    pub(crate) fn put(&mut self, b: &[u8]) {
        self.0[self.1..self.1 + b.len()].copy_from_slice(b);
        self.1 += b.len();
    }
}

/// A reader of one fixed-size record whose preamble has been checked.
pub(crate) struct Take<'a>(&'a [u8], usize);

impl<'a> Take<'a> {
    pub(crate) fn new(
        bytes: &'a [u8],
        len: usize,
        message: &'static str,
        magic: [u8; 4],
    ) -> Result<Self, WireError> {
        if bytes.len() != len {
            return Err(WireError::Size {
                message,
                got: bytes.len(),
                expected: len,
            });
        }
        if bytes[..4] != magic {
            return Err(WireError::Magic {
                message,
                got: bytes[..4].try_into().unwrap_or_default(),
                expected: magic,
            });
        }
        let format = u32::from_le_bytes(bytes[4..8].try_into().unwrap_or_default());
        if format != CAR_WIRE_FORMAT {
            return Err(WireError::Format {
                message,
                got: format,
                expected: CAR_WIRE_FORMAT,
            });
        }
        Ok(Self(bytes, 8))
    }

    pub(crate) fn array<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0u8; N];
        out.copy_from_slice(&self.0[self.1..self.1 + N]);
        self.1 += N;
        out
    }
    pub(crate) fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.array())
    }
    pub(crate) fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.array())
    }
    pub(crate) fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.array())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_round_trip_and_have_the_documented_size() {
        let r = SensorReading {
            seq: 7,
            stamp_ns: 1_700_000_000_000_000_000,
            pose: [1.5, -0.25, 3.0, 0.3],
        };
        let bytes = r.to_bytes();
        assert_eq!((bytes.len(), &bytes[..4]), (56, &b"LLCS"[..]));
        assert_eq!(SensorReading::from_bytes(&bytes).unwrap(), r);
        // x is the f64 at offset 24 (docs/architecture.md).
        assert_eq!(f64::from_le_bytes(bytes[24..32].try_into().unwrap()), 1.5);
        let c = Command {
            seq: 3,
            sensor_seq: 7,
            accel_mps2: -0.5,
            steer_rad: 0.125,
            flags: FLAG_STOP,
        };
        let bytes = c.to_bytes();
        assert_eq!((bytes.len(), &bytes[..4]), (48, &b"LLCC"[..]));
        assert_eq!(u32::from_le_bytes(bytes[40..44].try_into().unwrap()), 1);
        assert_eq!(Command::from_bytes(&bytes).unwrap(), c);
    }

    #[test]
    fn malformed_records_are_named() {
        let good = SensorReading {
            seq: 1,
            stamp_ns: 2,
            pose: [0.0; 4],
        }
        .to_bytes();
        let err = SensorReading::from_bytes(&good[..55]).unwrap_err();
        assert!(err.to_string().contains("56"), "{err}");
        let mut bad = good;
        bad[0] = b'X';
        assert!(matches!(
            SensorReading::from_bytes(&bad),
            Err(WireError::Magic { .. })
        ));
        let mut bad = good;
        bad[4] = 2;
        assert!(matches!(
            SensorReading::from_bytes(&bad),
            Err(WireError::Format { .. })
        ));
        for (offset, field) in [(24, "x"), (48, "v")] {
            let mut bad = good;
            bad[offset..offset + 8].copy_from_slice(&f64::NAN.to_le_bytes());
            let err = SensorReading::from_bytes(&bad).unwrap_err();
            assert!(err.to_string().contains(field), "{err}");
        }
        let mut bad = good;
        bad[48..56].copy_from_slice(&(-0.1f64).to_le_bytes());
        assert!(SensorReading::from_bytes(&bad).is_err());
    }

    #[test]
    fn control_words() {
        assert_eq!(Control::parse(b"estop").unwrap(), Control::EStop);
        assert_eq!(Control::parse(b" resume\n").unwrap(), Control::Resume);
        for bad in [&b"stop"[..], b"", &[0xff, 0xfe], &[b'e'; 100]] {
            assert!(Control::parse(bad).is_err(), "{bad:?}");
        }
    }
}
