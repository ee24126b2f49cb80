//! [`Ros2Vehicle`]: a ROS 2 robot reached through rmw_zenoh, the ROS 2 middleware on Zenoh —
//! no bridge on the robot. The car joins the robot's Zenoh router as a ROS 2 node
//! (`[car.ros2] node_name`): it subscribes to the robot's `nav_msgs/msg/Odometry` and
//! publishes `ackermann_msgs/msg/AckermannDriveStamped` and/or `geometry_msgs/msg/Twist`, CDR
//! encoded on rmw_zenoh's keys, with its attachments and liveliness tokens, so that `ros2 topic
//! echo` and `ros2 node list` on the robot see them ([`super::rmw_zenoh`]).
//!
//! A reading is the odometry's pose (x, y, yaw from the quaternion) and forward speed
//! (`twist.twist.linear.x`); its `seq` and `stamp_ns` are both the header stamp in ns, so
//! that the reading gate drops a replayed, reordered or old message as it does any other.
//! Odometry faster than the control period is taken once per period (the newest).

use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};

use llpm_sim::car::CarParams;
use llpm_transport::net::{
    ExternalPublisher, ExternalSession, ExternalSubscription, Liveliness, Payload, ZenohConfig,
};
use llpm_transport::record::now_ns;
use serde::{Deserialize, Serialize};

use super::inbox::Inbox;
use super::rmw_zenoh::{
    self, gid_of, Attachment, AttachmentError, EntityKind, History, NodeName, QosConfig,
    Reliability, RosType, ACKERMANN_TYPE, ODOMETRY_TYPE, TWIST_TYPE,
};
use super::ros2_msgs::{AckermannDriveStamped, Odometry, Time, Twist, MAX_ODOMETRY_BYTES};
use super::{Reading, Vehicle, Waker};
use crate::cdr::CdrWriter;
use crate::error::CarError;
use crate::wire::{Command, SensorReading};

/// A forward speed this far below 0 (m/s) is odometry noise at a standstill and read as 0;
/// further below, the car is reversing, which its policies never do: the reading is refused.
const SPEED_NOISE_MPS: f64 = 0.05;

/// `[car.ros2]`: the ROS 2 side of the `ros2` backend.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2VehicleConfig {
    /// `ROS_DOMAIN_ID` of the robot.
    pub domain_id: u32,
    /// The car node's namespace (`""`: none); relative topics go under it.
    pub namespace: String,
    /// The car node's name, as `ros2 node list` shows it.
    pub node_name: String,
    /// The odometry topic (`nav_msgs/msg/Odometry`); its pose must be of the rear axle in the
    /// track frame (docs/vehicle.md, "A ROS 2 car").
    pub odometry_topic: String,
    /// The drive topic (`ackermann_msgs/msg/AckermannDriveStamped`); `""`: none.
    pub drive_topic: String,
    /// The velocity topic (`geometry_msgs/msg/Twist`); `""`: none (the default).
    pub cmd_vel_topic: String,
    /// `header.frame_id` of the drive commands.
    pub frame_id: String,
    /// QoS of the odometry subscription (declared in its token; Zenoh matches any QoS).
    pub odometry_qos: QosConfig,
    /// QoS of the command publishers; `keep_all` is refused (rmw_zenoh would block a
    /// publisher on it, and the car's commands never wait).
    pub command_qos: QosConfig,
    /// Type hashes in keys and tokens (Jazzy and later); `false` writes
    /// `TypeHashNotSupported`, as rmw_zenoh does on Humble.
    pub type_hashes: bool,
    /// The robot's Zenoh router (rmw_zenohd), where every rmw_zenoh node connects.
    pub connect: Vec<String>,
    /// How the car joins it: `"client"` (default; a peer as rmw_zenoh's nodes are is routed
    /// to them only with gossip, which llpm's sessions keep off) or `"peer"`. The link is
    /// plain TCP to this computer's router (see docs/vehicle.md).
    pub mode: String,
}

impl Default for Ros2VehicleConfig {
    fn default() -> Self {
        Self {
            domain_id: 0,
            namespace: String::new(),
            node_name: "llpm_car".into(),
            odometry_topic: "odom".into(),
            drive_topic: "drive".into(),
            cmd_vel_topic: String::new(),
            frame_id: "base_link".into(),
            odometry_qos: QosConfig {
                reliability: Reliability::BestEffort,
                history: History::KeepLast,
                depth: 5,
            },
            command_qos: QosConfig {
                depth: 1,
                ..QosConfig::default()
            },
            type_hashes: true,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            mode: "client".into(),
        }
    }
}

/// One topic the car takes part in: its fully qualified name, data key and token.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Topic {
    /// The fully qualified name (`/odom`).
    pub name: String,
    /// The message type.
    pub ty: RosType,
    /// rmw_zenoh's data key.
    pub key: String,
    /// The entity's liveliness token.
    pub token: String,
}

/// The car node's names: node token, odometry, and the command topics it has.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Ros2Names {
    /// The node's liveliness token.
    pub node_token: String,
    /// The odometry subscription.
    pub odometry: Ros2Topic,
    /// The drive publisher, if any.
    pub drive: Option<Ros2Topic>,
    /// The velocity publisher, if any.
    pub cmd_vel: Option<Ros2Topic>,
}

impl Ros2VehicleConfig {
    /// Checks the names and QoS and derives every key and token for a session of `zid`.
    ///
    /// # Errors
    /// [`CarError::Config`] naming the `[car.ros2]` key.
    pub fn names(&self, zid: &str) -> Result<Ros2Names, CarError> {
        let bad = |key: &str, why: String| CarError::Config(format!("[car.ros2] {key}: {why}"));
        rmw_zenoh::check_name(&self.node_name, true)
            .map_err(|e| bad("node_name", format!("{:?} {e}", self.node_name)))?;
        if self.frame_id.is_empty() || self.frame_id.len() >= 256 || self.frame_id.contains('\0') {
            return Err(bad(
                "frame_id",
                format!("{:?}: expected 1 to 255 bytes", self.frame_id),
            ));
        }
        for (key, qos) in [
            ("odometry_qos", &self.odometry_qos),
            ("command_qos", &self.command_qos),
        ] {
            if !(1..=10_000).contains(&qos.depth) {
                return Err(bad(
                    key,
                    format!("depth = {}: expected 1 to 10000", qos.depth),
                ));
            }
        }
        if self.command_qos.history == History::KeepAll {
            return Err(bad(
                "command_qos",
                "history = \"keep_all\": the car's commands never wait for a subscriber; use keep_last"
                    .into(),
            ));
        }
        if self.drive_topic.is_empty() && self.cmd_vel_topic.is_empty() {
            return Err(bad(
                "drive_topic",
                "and cmd_vel_topic are both empty: the car would command nothing".into(),
            ));
        }
        let namespace = if self.namespace.is_empty() {
            "/".to_owned()
        } else {
            format!("/{}", self.namespace.trim_start_matches('/'))
        };
        let node = NodeName {
            domain: self.domain_id,
            zid: zid.to_owned(),
            nid: 0,
            namespace: namespace.clone(),
            name: self.node_name.clone(),
        };
        let hashes = self.type_hashes;
        let topic = |key: &str, name: &str, ty: RosType, id, kind, qos| {
            let fq = rmw_zenoh::qualify(&namespace, name).map_err(|e| bad(key, e))?;
            Ok::<_, CarError>(Ros2Topic {
                key: rmw_zenoh::topic_key(self.domain_id, &fq, &ty, hashes),
                token: node.entity_token(id, kind, &fq, &ty, hashes, qos),
                name: fq,
                ty,
            })
        };
        let odometry = topic(
            "odometry_topic",
            &self.odometry_topic,
            ODOMETRY_TYPE,
            1,
            EntityKind::Subscription,
            &self.odometry_qos,
        )?;
        let command = |key, name: &str, ty, id| {
            (!name.is_empty())
                .then(|| topic(key, name, ty, id, EntityKind::Publisher, &self.command_qos))
                .transpose()
        };
        Ok(Ros2Names {
            node_token: node.node_token(),
            odometry,
            drive: command("drive_topic", &self.drive_topic, ACKERMANN_TYPE, 2)?,
            cmd_vel: command("cmd_vel_topic", &self.cmd_vel_topic, TWIST_TYPE, 3)?,
        })
    }
}

/// A sensor reading from an Odometry message: pose of the rear axle, yaw from the
/// quaternion, forward speed; `seq` and `stamp_ns` the header stamp.
///
/// # Errors
/// What is wrong, naming the field: a stamp before the epoch, a value that is not finite, a
/// quaternion that is not a rotation (norm off 1 by more than 10 %), a car reversing.
pub fn reading_of(odom: &Odometry) -> Result<SensorReading, String> {
    let stamp_ns = odom.stamp.to_ns().ok_or_else(|| {
        format!(
            "header.stamp {}.{:09}: expected a time since the UNIX epoch",
            odom.stamp.sec, odom.stamp.nanosec
        )
    })?;
    let named = [
        ("pose.pose.position.x", odom.position[0]),
        ("pose.pose.position.y", odom.position[1]),
        ("pose.pose.orientation.x", odom.orientation[0]),
        ("pose.pose.orientation.y", odom.orientation[1]),
        ("pose.pose.orientation.z", odom.orientation[2]),
        ("pose.pose.orientation.w", odom.orientation[3]),
        ("twist.twist.linear.x", odom.linear[0]),
    ];
    if let Some((field, value)) = named.iter().find(|(_, v)| !v.is_finite()) {
        return Err(format!("{field} = {value}: expected a finite number"));
    }
    let [qx, qy, qz, qw] = odom.orientation;
    let norm2 = qx * qx + qy * qy + qz * qz + qw * qw;
    if !(0.81..=1.21).contains(&norm2) {
        return Err(format!(
            "pose.pose.orientation has norm {:.3}: expected a unit quaternion",
            norm2.sqrt()
        ));
    }
    let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
    let v = odom.linear[0];
    if v < -SPEED_NOISE_MPS {
        return Err(format!(
            "twist.twist.linear.x = {v}: the car is reversing (expected >= -{SPEED_NOISE_MPS} m/s)"
        ));
    }
    Ok(SensorReading {
        seq: stamp_ns,
        stamp_ns,
        pose: [odom.position[0], odom.position[1], yaw, v.max(0.0)],
    })
}

/// One command publisher with its GID and counter.
struct CommandPort {
    publisher: ExternalPublisher,
    gid: [u8; rmw_zenoh::GID_BYTES],
    sent: i64,
    _token: Liveliness,
}

impl CommandPort {
    fn put(&mut self, payload: &[u8], stamp_ns: u64) -> Result<(), CarError> {
        self.sent += 1;
        let attachment = Attachment {
            sequence_number: self.sent,
            source_timestamp: i64::try_from(stamp_ns).unwrap_or(i64::MAX),
            gid: self.gid,
        };
        self.publisher
            .put(payload, &attachment.to_bytes())
            .map_err(|e| CarError::Vehicle(e.to_string()))
    }
}

/// A ROS 2 robot on rmw_zenoh.
pub struct Ros2Vehicle {
    inbox: Arc<Inbox>,
    period: Duration,
    /// A reading is taken no earlier than this (one period after the last, less a tenth).
    due: Option<Instant>,
    /// The `seq` and speed of the last reading handed out, for the speed a command asks.
    last: Option<(u64, f64)>,
    params: CarParams,
    frame_id: String,
    drive: Option<CommandPort>,
    cmd_vel: Option<CommandPort>,
    writer: CdrWriter,
    names: Ros2Names,
    // Dropped last: the subscription, the node's token, then the session.
    _odometry: ExternalSubscription,
    _odometry_token: Liveliness,
    _node_token: Liveliness,
    _session: ExternalSession,
}

impl Ros2Vehicle {
    /// Joins the robot's router as the node of `config`, declares its tokens, subscribes to the
    /// odometry and declares the command publishers; each valid odometry message wakes
    /// `waker`. `period` is the car's control period, `params` its vehicle parameters (the
    /// speed limit and wheelbase of the commands).
    ///
    /// # Errors
    /// [`CarError::Config`] for bad names or QoS, [`CarError::Net`] if the session or a
    /// declaration fails.
    pub fn open(
        config: &Ros2VehicleConfig,
        params: &CarParams,
        period: Duration,
        waker: Arc<Waker>,
    ) -> Result<Self, CarError> {
        let zenoh = ZenohConfig {
            mode: config.mode.clone(),
            connect: config.connect.clone(),
            ..ZenohConfig::default()
        };
        let session = ExternalSession::open(&zenoh, "[car.ros2]")?;
        let names = config.names(&session.zid())?;
        let node_token = session.liveliness_token(&names.node_token)?;
        let inbox = Arc::new(Inbox::default());
        let shared = Arc::clone(&inbox);
        let dropped = format!("{}: dropped an odometry message", names.odometry.name);
        let odometry = session.subscribe(&names.odometry.key, move |payload, attachment| {
            let arrived = Instant::now();
            let decoded = decode_odometry(payload, attachment);
            shared.offer(decoded, arrived, &waker, &dropped);
        })?;
        let odometry_token = session.liveliness_token(&names.odometry.token)?;
        let port = |topic: &Option<Ros2Topic>| -> Result<Option<CommandPort>, CarError> {
            let Some(topic) = topic else { return Ok(None) };
            Ok(Some(CommandPort {
                publisher: session.dropping_publisher(&topic.key)?,
                gid: gid_of(&topic.token),
                sent: 0,
                _token: session.liveliness_token(&topic.token)?,
            }))
        };
        let drive = port(&names.drive)?;
        let cmd_vel = port(&names.cmd_vel)?;
        tracing::info!(
            "ros2 backend: node {} in domain {} (zenoh {}), odometry {}, commands {}",
            config.node_name,
            config.domain_id,
            session.zid(),
            names.odometry.name,
            [&names.drive, &names.cmd_vel]
                .iter()
                .filter_map(|t| t.as_ref().map(|t| format!("{} ({})", t.name, t.ty.ros)))
                .collect::<Vec<_>>()
                .join(", ")
        );
        Ok(Self {
            inbox,
            period,
            due: None,
            last: None,
            params: params.clone(),
            frame_id: config.frame_id.clone(),
            drive,
            cmd_vel,
            writer: CdrWriter::default(),
            names,
            _odometry: odometry,
            _odometry_token: odometry_token,
            _node_token: node_token,
            _session: session,
        })
    }

    /// The node's keys and tokens.
    pub fn names(&self) -> &Ros2Names {
        &self.names
    }

    /// The speed (m/s) and steering angle (rad) that `command` asks of the vehicle: after a
    /// STOP, standing still with the wheels straight; otherwise the reading's speed plus one
    /// control step `Δt` (the vehicle's `dt_s`, what the policy was trained for) of the
    /// commanded acceleration, within `[0, max_speed_mps]`.
    fn targets(&self, command: &Command) -> (f64, f64) {
        if command.is_stop() {
            return (0.0, 0.0);
        }
        let v = match self.last {
            Some((seq, v)) if seq == command.sensor_seq => v,
            _ => 0.0,
        };
        let speed =
            (v + command.accel_mps2 * self.params.dt_s).clamp(0.0, self.params.max_speed_mps);
        (speed, command.steer_rad)
    }
}

/// An odometry message and its attachment as a reading, or why not.
fn decode_odometry(
    payload: Payload<'_>,
    attachment: Option<Payload<'_>>,
) -> Result<SensorReading, String> {
    // Sizes are checked before anything is copied.
    let attachment = attachment.ok_or_else(|| AttachmentError::Missing.to_string())?;
    if attachment.len() != rmw_zenoh::ATTACHMENT_BYTES {
        let got = attachment.len();
        return Err(AttachmentError::Size { got }.to_string());
    }
    Attachment::from_bytes(&attachment.to_vec()).map_err(|e| e.to_string())?;
    let len = payload.len();
    if len > MAX_ODOMETRY_BYTES {
        return Err(format!(
            "{}: {len} bytes, expected at most {MAX_ODOMETRY_BYTES}",
            ODOMETRY_TYPE.ros
        ));
    }
    let bytes = payload.to_vec();
    let odom = Odometry::decode(&bytes).map_err(|e| e.to_string())?;
    reading_of(&odom).map_err(|e| format!("{}: {e}", ODOMETRY_TYPE.ros))
}

impl Vehicle for Ros2Vehicle {
    fn poll(&mut self, _now: Instant) -> Option<Reading> {
        let mut newest = self.inbox.newest.lock().unwrap_or_else(|e| e.into_inner());
        let reading = (*newest)?;
        // Faster odometry is taken once per period: a reading that came more than a tenth of
        // a period before the next one is due waits for a newer one.
        if self
            .due
            .is_some_and(|due| reading.arrived + self.period / 10 < due)
        {
            return None;
        }
        *newest = None;
        drop(newest);
        let from = self.due.map_or(reading.arrived, |d| d.max(reading.arrived));
        self.due = Some(from + self.period);
        self.last = Some((reading.sensors.seq, reading.sensors.pose[3]));
        Some(reading)
    }

    fn next_due(&self) -> Option<Instant> {
        None
    }

    fn send(&mut self, command: &Command) -> Result<(), CarError> {
        let (speed, steer) = self.targets(command);
        let stamp_ns = now_ns();
        let mut result = Ok(());
        if let Some(port) = self.drive.as_mut() {
            // STOP: speed 0 reached at the car's braking limit, wheels straight.
            let drive = AckermannDriveStamped {
                stamp: Time::from_ns(stamp_ns),
                steering_angle: steer as f32,
                steering_angle_velocity: 0.0,
                speed: speed as f32,
                acceleration: if command.is_stop() {
                    self.params.max_accel_mps2 as f32
                } else {
                    command.accel_mps2.abs() as f32
                },
                jerk: 0.0,
            };
            drive.encode(&self.frame_id, &mut self.writer);
            result = port.put(self.writer.bytes(), stamp_ns);
        }
        if let Some(port) = self.cmd_vel.as_mut() {
            let twist = Twist {
                linear: [speed, 0.0, 0.0],
                angular: [0.0, 0.0, speed * steer.tan() / self.params.wheelbase_m],
            };
            twist.encode(&mut self.writer);
            result = result.and(port.put(self.writer.bytes(), stamp_ns));
        }
        result
    }

    fn rejected(&self) -> u64 {
        self.inbox.rejected.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn odom(yaw: f64, v: f64) -> Odometry {
        Odometry {
            stamp: Time {
                sec: 1_700_000_000,
                nanosec: 5,
            },
            position: [1.5, -0.5, 0.0],
            orientation: [0.0, 0.0, (yaw / 2.0).sin(), (yaw / 2.0).cos()],
            linear: [v, 0.0, 0.0],
            angular: [0.0; 3],
        }
    }

    #[test]
    fn odometry_becomes_a_reading_with_the_yaw_of_its_quaternion() {
        for yaw in [0.0, 0.7, -2.5, 3.1] {
            let r = reading_of(&odom(yaw, 0.3)).unwrap();
            assert!((r.pose[2] - yaw).abs() < 1e-12, "{yaw} → {}", r.pose[2]);
            assert_eq!(r.pose[..2], [1.5, -0.5]);
            assert_eq!(r.pose[3], 0.3);
            assert_eq!(r.seq, 1_700_000_000_000_000_005);
            assert_eq!(r.stamp_ns, r.seq);
        }
        // Noise at a standstill reads as 0; reversing, NaN or a bad quaternion is refused.
        assert_eq!(reading_of(&odom(0.0, -0.01)).unwrap().pose[3], 0.0);
        let e = reading_of(&odom(0.0, -0.2)).unwrap_err();
        assert!(e.contains("twist.twist.linear.x"), "{e}");
        let mut bad = odom(0.0, 0.1);
        bad.position[1] = f64::NAN;
        assert!(reading_of(&bad)
            .unwrap_err()
            .contains("pose.pose.position.y"));
        bad = odom(0.0, 0.1);
        bad.orientation = [0.0; 4];
        assert!(reading_of(&bad).unwrap_err().contains("unit quaternion"));
        bad = odom(0.0, 0.1);
        bad.stamp.sec = -3;
        assert!(reading_of(&bad).unwrap_err().contains("header.stamp"));
    }

    #[test]
    fn the_default_names_are_rmw_zenohs_for_odom_and_drive() {
        let names = Ros2VehicleConfig::default().names("1234abcd").unwrap();
        assert_eq!(
            names.odometry.key,
            "0/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0"
        );
        assert_eq!(names.node_token, "@ros2_lv/0/1234abcd/0/0/NN/%/%/llpm_car");
        let drive = names.drive.unwrap();
        assert_eq!(
            drive.token,
            "@ros2_lv/0/1234abcd/0/2/MP/%/%/llpm_car/%drive/ackermann_msgs::msg::dds_::AckermannDriveStamped_/RIHS01_48ca7612a08d3bb72744fd98b71b7cf2ea24c6ad50fa4e1aa0bbad963c90d8cf/::,1:,:,:,,"
        );
        assert!(names.cmd_vel.is_none());
        let ns = Ros2VehicleConfig {
            namespace: "car7".into(),
            cmd_vel_topic: "/cmd_vel".into(),
            type_hashes: false,
            domain_id: 3,
            ..Ros2VehicleConfig::default()
        }
        .names("ff")
        .unwrap();
        assert_eq!(
            ns.odometry.key,
            "3/car7/odom/nav_msgs::msg::dds_::Odometry_/TypeHashNotSupported"
        );
        assert_eq!(ns.cmd_vel.unwrap().name, "/cmd_vel");
        assert!(
            ns.node_token.ends_with("/NN/%/%car7/llpm_car"),
            "{}",
            ns.node_token
        );
    }

    #[test]
    fn bad_names_and_qos_name_their_key() {
        let check = |c: Ros2VehicleConfig, key: &str| {
            let e = c.names("ff").unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        };
        let d = Ros2VehicleConfig::default;
        check(
            Ros2VehicleConfig {
                node_name: "a/b".into(),
                ..d()
            },
            "node_name",
        );
        check(
            Ros2VehicleConfig {
                odometry_topic: "od om".into(),
                ..d()
            },
            "odometry_topic",
        );
        check(
            Ros2VehicleConfig {
                drive_topic: String::new(),
                ..d()
            },
            "cmd_vel_topic are both empty",
        );
        let mut c = d();
        c.command_qos.history = History::KeepAll;
        check(c, "command_qos");
        let mut c = d();
        c.odometry_qos.depth = 0;
        check(c, "odometry_qos");
    }
}
