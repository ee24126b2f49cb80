//! The three ROS 2 messages the `ros2` backend speaks, in CDR ([`crate::cdr`]): it reads
//! `nav_msgs/msg/Odometry` and writes `ackermann_msgs/msg/AckermannDriveStamped` and
//! `geometry_msgs/msg/Twist`. Field names in errors are the messages' own
//! (`pose.pose.orientation.w`), so a robot's developer can find them in `ros2 interface show`.

use crate::cdr::{CdrError, CdrReader, CdrWriter};

/// Longest `frame_id` read (terminator included); a frame name is a few dozen bytes.
pub const MAX_FRAME_ID_BYTES: usize = 256;
/// Largest Odometry message read: two frame ids at their bound and the fixed part (4 + 8 +
/// 2 × (4 + 256) + 7 × 8 + 36 × 8 + 6 × 8 + 36 × 8 = 1212 bytes, with alignment under 1300).
pub const MAX_ODOMETRY_BYTES: usize = 1300;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Time {
    /// Seconds (of the UNIX epoch for a system clock).
    pub sec: i32,
    /// Nanoseconds within the second, below 10⁹.
    pub nanosec: u32,
}

impl Time {
    /// `ns` since the epoch as a `Time` (seconds saturate at `i32::MAX`, year 2038).
    pub fn from_ns(ns: u64) -> Self {
        Self {
            sec: i32::try_from(ns / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (ns % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch, if the stamp is one (`sec ≥ 0`, `nanosec < 10⁹`).
    pub fn to_ns(self) -> Option<u64> {
        let sec = u64::try_from(self.sec).ok()?;
        (self.nanosec < 1_000_000_000).then(|| sec * 1_000_000_000 + u64::from(self.nanosec))
    }
}

/// What the car takes of a `nav_msgs/msg/Odometry`: the header stamp, the pose of the child
/// frame in the header's frame (position, orientation quaternion) and its twist (in the child
/// frame). Frame ids and covariances are checked and skipped.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Odometry {
    /// `header.stamp`.
    pub stamp: Time,
    /// `pose.pose.position` x, y, z (m).
    pub position: [f64; 3],
    /// `pose.pose.orientation` x, y, z, w.
    pub orientation: [f64; 4],
    /// `twist.twist.linear` x, y, z (m/s).
    pub linear: [f64; 3],
    /// `twist.twist.angular` x, y, z (rad/s).
    pub angular: [f64; 3],
}

/// The ROS type name of [`Odometry`].
pub const ODOMETRY: &str = "nav_msgs/msg/Odometry";

impl Odometry {
    /// Decodes an Odometry message (CDR, encapsulation header first).
    ///
    /// # Errors
    /// [`CdrError`] naming the field that does not fit; a message of more than
    /// [`MAX_ODOMETRY_BYTES`] is refused before it is read.
    pub fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        if bytes.len() > MAX_ODOMETRY_BYTES {
            return Err(CdrError::TooLong {
                message: ODOMETRY,
                len: bytes.len(),
                max: MAX_ODOMETRY_BYTES,
            });
        }
        let mut r = CdrReader::new(ODOMETRY, bytes)?;
        let stamp = Time {
            sec: r.i32("header.stamp.sec")?,
            nanosec: r.u32("header.stamp.nanosec")?,
        };
        r.string("header.frame_id", MAX_FRAME_ID_BYTES)?;
        r.string("child_frame_id", MAX_FRAME_ID_BYTES)?;
        let position = [
            r.f64("pose.pose.position.x")?,
            r.f64("pose.pose.position.y")?,
            r.f64("pose.pose.position.z")?,
        ];
        let orientation = [
            r.f64("pose.pose.orientation.x")?,
            r.f64("pose.pose.orientation.y")?,
            r.f64("pose.pose.orientation.z")?,
            r.f64("pose.pose.orientation.w")?,
        ];
        for _ in 0..36 {
            r.f64("pose.covariance")?;
        }
        let linear = [
            r.f64("twist.twist.linear.x")?,
            r.f64("twist.twist.linear.y")?,
            r.f64("twist.twist.linear.z")?,
        ];
        let angular = [
            r.f64("twist.twist.angular.x")?,
            r.f64("twist.twist.angular.y")?,
            r.f64("twist.twist.angular.z")?,
        ];
        for _ in 0..36 {
            r.f64("twist.covariance")?;
        }
        r.finish()?;
        Ok(Self {
            stamp,
            position,
            orientation,
            linear,
            angular,
        })
    }

    /// Encodes the message with the given frame ids (zero covariances): what a robot's
    /// odometry publisher sends, for tests.
    pub fn encode(&self, frame_id: &str, child_frame_id: &str, w: &mut CdrWriter) {
        w.begin()
            .i32(self.stamp.sec)
            .u32(self.stamp.nanosec)
            .string(frame_id)
            .string(child_frame_id);
        for v in self.position.iter().chain(&self.orientation) {
            w.f64(*v);
        }
        for _ in 0..36 {
            w.f64(0.0);
        }
        for v in self.linear.iter().chain(&self.angular) {
            w.f64(*v);
        }
        for _ in 0..36 {
            w.f64(0.0);
        }
    }
}

/// `ackermann_msgs/msg/AckermannDriveStamped`: a header and an `AckermannDrive`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AckermannDriveStamped {
    /// `header.stamp`.
    pub stamp: Time,
    /// `drive.steering_angle` (rad, positive left): the virtual front wheel's angle.
    pub steering_angle: f32,
    /// `drive.steering_angle_velocity` (rad/s; 0: as fast as possible).
    pub steering_angle_velocity: f32,
    /// `drive.speed` (m/s, negative reverses): the speed to reach.
    pub speed: f32,
    /// `drive.acceleration` (m/s², a magnitude; 0: as fast as possible).
    pub acceleration: f32,
    /// `drive.jerk` (m/s³; 0: as fast as possible).
    pub jerk: f32,
}

/// The ROS type name of [`AckermannDriveStamped`].
pub const ACKERMANN_DRIVE_STAMPED: &str = "ackermann_msgs/msg/AckermannDriveStamped";

impl AckermannDriveStamped {
    /// Encodes the message with `frame_id` in its header.
    pub fn encode(&self, frame_id: &str, w: &mut CdrWriter) {
        w.begin()
            .i32(self.stamp.sec)
            .u32(self.stamp.nanosec)
            .string(frame_id)
            .f32(self.steering_angle)
            .f32(self.steering_angle_velocity)
            .f32(self.speed)
            .f32(self.acceleration)
            .f32(self.jerk);
    }

    /// Decodes the message (tests; and any tool that reads the car's commands).
    ///
    /// # Errors
    /// [`CdrError`] naming the field.
    pub fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(ACKERMANN_DRIVE_STAMPED, bytes)?;
        let stamp = Time {
            sec: r.i32("header.stamp.sec")?,
            nanosec: r.u32("header.stamp.nanosec")?,
        };
        r.string("header.frame_id", MAX_FRAME_ID_BYTES)?;
        let msg = Self {
            stamp,
            steering_angle: r.f32("drive.steering_angle")?,
            steering_angle_velocity: r.f32("drive.steering_angle_velocity")?,
            speed: r.f32("drive.speed")?,
            acceleration: r.f32("drive.acceleration")?,
            jerk: r.f32("drive.jerk")?,
        };
        r.finish()?;
        Ok(msg)
    }
}

/// `geometry_msgs/msg/Twist`: linear and angular velocity.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// `linear` x, y, z (m/s).
    pub linear: [f64; 3],
    /// `angular` x, y, z (rad/s).
    pub angular: [f64; 3],
}

/// The ROS type name of [`Twist`].
pub const TWIST: &str = "geometry_msgs/msg/Twist";

impl Twist {
    /// Encodes the message.
    pub fn encode(&self, w: &mut CdrWriter) {
        w.begin();
        for v in self.linear.iter().chain(&self.angular) {
            w.f64(*v);
        }
    }

    /// Decodes the message.
    ///
    /// # Errors
    /// [`CdrError`] naming the field.
    pub fn decode(bytes: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(TWIST, bytes)?;
        let msg = Self {
            linear: [r.f64("linear.x")?, r.f64("linear.y")?, r.f64("linear.z")?],
            angular: [
                r.f64("angular.x")?,
                r.f64("angular.y")?,
                r.f64("angular.z")?,
            ],
        };
        r.finish()?;
        Ok(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odometry() -> Odometry {
        Odometry {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 123_456_789,
            },
            position: [1.0, -2.0, 0.0],
            orientation: [0.0, 0.0, 0.5f64.sin(), 0.5f64.cos()],
            linear: [0.3, 0.0, 0.0],
            angular: [0.0, 0.0, 0.1],
        }
    }

    #[test]
    fn odometry_round_trips_and_has_the_cdr_size_of_its_fields() {
        let mut w = CdrWriter::default();
        odometry().encode("odom", "base_link", &mut w);
        // header 4 | stamp 8 | "odom\0" 4+5 → 17, pad to 20 | "base_link\0" 4+10 → 34,
        // pad to 40 | 7 + 36 + 6 + 36 doubles.
        assert_eq!(w.bytes().len(), 4 + 40 + 85 * 8);
        assert_eq!(Odometry::decode(w.bytes()).unwrap(), odometry());
    }

    #[test]
    fn every_cut_of_an_odometry_message_is_an_error_naming_a_field() {
        let mut w = CdrWriter::default();
        odometry().encode("odom", "base_link", &mut w);
        let good = w.bytes();
        for n in 0..good.len() {
            let e = Odometry::decode(&good[..n]).unwrap_err().to_string();
            assert!(e.starts_with("nav_msgs/msg/Odometry: "), "{e}");
        }
        let e = Odometry::decode(&good[..good.len() - 8])
            .unwrap_err()
            .to_string();
        assert!(e.contains("`twist.covariance`"), "{e}");
        let too_long = vec![0u8; MAX_ODOMETRY_BYTES + 1];
        assert!(Odometry::decode(&too_long).is_err());
    }

    #[test]
    fn drive_commands_round_trip() {
        let mut w = CdrWriter::default();
        let drive = AckermannDriveStamped {
            stamp: Time::from_ns(1_700_000_000_500_000_000),
            steering_angle: -0.2,
            speed: 0.35,
            acceleration: 0.5,
            ..AckermannDriveStamped::default()
        };
        drive.encode("base_link", &mut w);
        // header 4 | stamp 8 | "base_link\0" 4+10 → 22, pad to 24 | 5 floats.
        assert_eq!(w.bytes().len(), 4 + 24 + 20);
        assert_eq!(AckermannDriveStamped::decode(w.bytes()).unwrap(), drive);
        let twist = Twist {
            linear: [0.35, 0.0, 0.0],
            angular: [0.0, 0.0, -0.27],
        };
        twist.encode(&mut w);
        assert_eq!(w.bytes().len(), 4 + 48);
        assert_eq!(Twist::decode(w.bytes()).unwrap(), twist);
    }

    #[test]
    fn stamps_convert_to_ns_and_back() {
        let t = Time::from_ns(1_700_000_000_000_000_001);
        assert_eq!(t.to_ns(), Some(1_700_000_000_000_000_001));
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_ns(),
            None
        );
        assert_eq!(
            Time {
                sec: 0,
                nanosec: 1_000_000_000
            }
            .to_ns(),
            None
        );
    }
}
