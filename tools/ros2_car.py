#!/usr/bin/env python3
"""ros2_car: a simulated ROS 2 car on rmw_zenoh's wire format, for `llpm car --backend ros2`.

It plays what a real robot running ROS 2 with rmw_zenoh would show the car, written from
rmw_zenoh's design document (ros2/rmw_zenoh, docs/design.md) and independent of llpm's Rust
code: the messages are encoded and decoded by the `rosbags` package's CDR codec, the type
hashes computed by rosbags (REP-2016), the attachments made and read by Zenoh's own
serializer (`zenoh.ext`).

- It is a node `ros2_car` in domain `--domain` (0) with a liveliness token of kind NN, publishes
  `nav_msgs/msg/Odometry` on `--odom` (`/odom`) with an MP token and, on each message, the
  attachment (int64 sequence number, int64 source timestamp, the 16-byte publisher GID);
- it subscribes (MS tokens) to `ackermann_msgs/msg/AckermannDriveStamped` on `--drive`
  (`/drive`) and `geometry_msgs/msg/Twist` on `--cmd-vel` (`/cmd_vel`), and checks every
  message field by field: its key, its attachment (33 bytes, sequence numbers counting up by
  one, one GID per publisher, a source timestamp near its own clock), the decoded fields
  within the car's limits, a STOP as speed 0, wheels straight, braking at the car's limit;
- before it starts, it waits (`--wait-car`) for the car's tokens: a node, a subscription on
  its odometry topic and a publisher on each command topic, with rosbags' types and hashes.

Each period (`--period` wall seconds) it applies the newest drive command (a speed to reach at
most at `acceleration` m/s^2, and a steering angle), integrates one control step `--dt` of a
kinematic bicycle with the robot car's parameters (5 sub-steps), and publishes the odometry
(pose of the rear axle in the track frame, forward speed, header stamp = now). The dead-man
rule of docs/vehicle.md: no command for 2 periods brakes to a standstill. It ends at the path's
end (`--until-end`) or after `--max-readings`, and writes `--summary` (JSON). `--hostile N`
first sends N malformed odometry messages (no attachment, a cut CDR message, a NaN pose),
which the car must drop and count.

Run with a Python that has eclipse-zenoh 1.10.0 and rosbags 0.11.9, beside a Zenoh router:

    llpm router --listen tcp/127.0.0.1:7447             # stands in for rmw_zenohd
    llpm car --backend ros2 ...                         # [car.ros2] connects to it
    python3 tools/ros2_car.py --connect tcp/127.0.0.1:7447 --until-end --summary s.json
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from zenoh.ext import Int64, z_deserialize, z_serialize

PATHS_DIR = Path(__file__).resolve().parent.parent / "sim" / "data" / "paths"

# ackermann_msgs is not in rosbags' stores: its two definitions, as the package ships them.
ACKERMANN_DRIVE = """float32 steering_angle
float32 steering_angle_velocity
float32 speed
float32 acceleration
float32 jerk
"""
ACKERMANN_DRIVE_STAMPED = """std_msgs/Header header
AckermannDrive drive
"""

ODOMETRY = "nav_msgs/msg/Odometry"
DRIVE = "ackermann_msgs/msg/AckermannDriveStamped"
TWIST = "geometry_msgs/msg/Twist"

# The robot car ("hardware" parameters of llpm's car, docs/vehicle.md).
DT_S = 0.5
SUBSTEPS = 5
WHEELBASE_M = 0.26
MAX_STEER_RAD = 0.45
MAX_ACCEL_MPS2 = 0.5
MAX_SPEED_MPS = 0.8
# float32 rounding of the commands, and slack for the clocks of two processes.
F32 = 1e-5


def typestore():
    """rosbags' Jazzy types plus ackermann_msgs."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    types.update(get_types_from_msg(ACKERMANN_DRIVE, "ackermann_msgs/msg/AckermannDrive"))
    types.update(get_types_from_msg(ACKERMANN_DRIVE_STAMPED, DRIVE))
    store.register(types)
    return store


def dds_name(ros_type: str) -> str:
    """`pkg/msg/Name` -> `pkg::msg::dds_::Name_`, the type name in rmw_zenoh's keys."""
    pkg, kind, name = ros_type.split("/")
    return f"{pkg}::{kind}::dds_::{name}_"


def mangle(name: str) -> str:
    return name.replace("/", "%")


def topic_key(domain: int, topic: str, ros_type: str, type_hash: str) -> str:
    return f"{domain}/{topic.strip('/')}/{dds_name(ros_type)}/{type_hash}"


def load_path(name: str):
    rows = []
    for line in (PATHS_DIR / f"{name}.csv").read_text().splitlines():
        if line.startswith("#") or line.startswith("x"):
            continue
        x, y = line.split(",")
        rows.append((float(x), float(y)))
    return rows


def lateral(path, x: float, y: float) -> float:
    """Distance from (x, y) to the polyline."""
    best = math.inf
    for (ax, ay), (bx, by) in zip(path, path[1:]):
        dx, dy = bx - ax, by - ay
        t = max(0.0, min(1.0, ((x - ax) * dx + (y - ay) * dy) / (dx * dx + dy * dy)))
        best = min(best, math.hypot(x - ax - t * dx, y - ay - t * dy))
    return best


class Checks:
    """Every violation of the format, kept as a sentence (the summary's `errors`)."""

    def __init__(self):
        self.errors: list[str] = []
        self.lock = threading.Lock()

    def fail(self, what: str):
        with self.lock:
            if len(self.errors) < 50:
                self.errors.append(what)


class Commands:
    """The car's commands as they arrive: checked, decoded, the newest drive kept."""

    def __init__(self, store, checks: Checks, gids: dict):
        self.store, self.checks, self.gids = store, checks, gids
        self.lock = threading.Lock()
        self.drive = None  # (speed, acceleration, steering_angle, arrival)
        self.counts = {"drive": 0, "cmd_vel": 0, "stops": 0}
        self.seqs: dict[str, int] = {}
        self.first_drive = None
        self.last_v = 0.0  # the speed of the last odometry published
        self.twists: dict[int, tuple] = {}
        self.drives: dict[int, tuple] = {}

    def attachment(self, what: str, sample) -> int | None:
        """Checks the rmw_zenoh attachment of `sample`; returns its source timestamp."""
        att = sample.attachment
        if att is None:
            self.checks.fail(f"{what}: no attachment")
            return None
        raw = att.to_bytes()
        if len(raw) != 33 or raw[16] != 16:
            self.checks.fail(f"{what}: attachment of {len(raw)} bytes {raw.hex()}, expected 8+8+1+16")
            return None
        seq, stamp, gid = z_deserialize(tuple[Int64, Int64, bytes], att)
        last = self.seqs.get(what)
        if last is not None and seq != last + 1:
            self.checks.fail(f"{what}: sequence number {seq} after {last}")
        self.seqs[what] = seq
        known = self.gids.setdefault(what, gid)
        if known != gid:
            self.checks.fail(f"{what}: GID {gid.hex()} after {known.hex()}")
        if abs(stamp - time.time_ns()) > 5e9:
            self.checks.fail(f"{what}: source timestamp {stamp} is not near this clock")
        return stamp

    def on_drive(self, sample):
        stamp = self.attachment("drive", sample)
        try:
            msg = self.store.deserialize_cdr(sample.payload.to_bytes(), DRIVE)
        except Exception as exc:  # noqa: BLE001 — any decoding failure is a finding
            self.checks.fail(f"drive: rosbags cannot decode it: {exc}")
            return
        d = msg.drive
        head = msg.header
        if head.frame_id != "base_link":
            self.checks.fail(f"drive: header.frame_id {head.frame_id!r}")
        header_ns = head.stamp.sec * 1_000_000_000 + head.stamp.nanosec
        if stamp is not None and header_ns != stamp:
            self.checks.fail(f"drive: header.stamp {header_ns} is not the source timestamp {stamp}")
        if d.steering_angle_velocity != 0.0 or d.jerk != 0.0:
            self.checks.fail(f"drive: steering_angle_velocity {d.steering_angle_velocity}, jerk {d.jerk}")
        if not (abs(d.steering_angle) <= MAX_STEER_RAD + F32 and -F32 <= d.speed <= MAX_SPEED_MPS + F32
                and -F32 <= d.acceleration <= MAX_ACCEL_MPS2 + F32):
            self.checks.fail(f"drive: beyond the car's limits: {d}")
        with self.lock:
            v = self.last_v
            stop = d.speed == 0.0 and d.steering_angle == 0.0 and abs(d.acceleration - MAX_ACCEL_MPS2) < F32
            if stop:
                self.counts["stops"] += 1
            else:
                # The speed the car reaches after one step at the commanded acceleration.
                reached = [min(max(v + s * d.acceleration * DT_S, 0.0), MAX_SPEED_MPS) for s in (1, -1)]
                if min(abs(d.speed - r) for r in reached) > 1e-4:
                    self.checks.fail(f"drive: speed {d.speed} is not {v} m/s ± acceleration {d.acceleration} × {DT_S} s")
                if self.first_drive is None:
                    self.first_drive = {
                        "steering_angle": d.steering_angle, "speed": d.speed,
                        "acceleration": d.acceleration, "frame_id": head.frame_id,
                    }
            self.counts["drive"] += 1
            self.drive = (d.speed, d.acceleration, d.steering_angle, time.monotonic())
            if stamp is not None:
                self.drives[stamp] = (d.speed, d.steering_angle)

    def on_twist(self, sample):
        stamp = self.attachment("cmd_vel", sample)
        try:
            msg = self.store.deserialize_cdr(sample.payload.to_bytes(), TWIST)
        except Exception as exc:  # noqa: BLE001
            self.checks.fail(f"cmd_vel: rosbags cannot decode it: {exc}")
            return
        with self.lock:
            self.counts["cmd_vel"] += 1
            if stamp is not None:
                self.twists[stamp] = (msg.linear.x, msg.angular.z, msg.linear.y, msg.angular.x)

    def newest(self):
        with self.lock:
            return self.drive

    def pair_twists(self):
        """Each Twist against the drive command of the same cycle (same source timestamp)."""
        paired = 0
        for stamp, (vx, wz, vy, wx) in self.twists.items():
            drive = self.drives.get(stamp)
            if drive is None:
                continue
            speed, steer = drive
            paired += 1
            want = speed * math.tan(steer) / WHEELBASE_M
            if abs(vx - speed) > F32 or abs(wz - want) > 1e-4 or vy != 0.0 or wx != 0.0:
                self.checks.fail(f"cmd_vel: linear.x {vx}, angular.z {wz} for speed {speed}, steer {steer}")
        return paired


def odometry(store, x, y, yaw, v, stamp_ns):
    t = store.types
    Time = t["builtin_interfaces/msg/Time"]
    g = "geometry_msgs/msg/"
    msg = t[ODOMETRY](
        header=t["std_msgs/msg/Header"](
            stamp=Time(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000), frame_id="odom"
        ),
        child_frame_id="base_link",
        pose=t[g + "PoseWithCovariance"](
            pose=t[g + "Pose"](
                position=t[g + "Point"](x=x, y=y, z=0.0),
                orientation=t[g + "Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)),
            ),
            covariance=np.zeros(36),
        ),
        twist=t[g + "TwistWithCovariance"](
            twist=t[g + "Twist"](
                linear=t[g + "Vector3"](x=v, y=0.0, z=0.0), angular=t[g + "Vector3"](x=0.0, y=0.0, z=0.0)
            ),
            covariance=np.zeros(36),
        ),
    )
    return bytes(store.serialize_cdr(msg, ODOMETRY))


def step(pose, command, dead):
    """One control step of the bicycle from `pose` under `command` (speed, accel, steer)."""
    x, y, yaw, v = pose
    if command is None or dead:
        speed, accel, steer = 0.0, MAX_ACCEL_MPS2, 0.0
    else:
        speed, accel, steer = command[:3]
        accel = MAX_ACCEL_MPS2 if accel == 0.0 else min(accel, MAX_ACCEL_MPS2)
    steer = max(-MAX_STEER_RAD, min(MAX_STEER_RAD, steer))
    speed = max(0.0, min(MAX_SPEED_MPS, speed))
    h = DT_S / SUBSTEPS
    for _ in range(SUBSTEPS):
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
        yaw += v / WHEELBASE_M * math.tan(steer) * h
        v += max(-accel * h, min(accel * h, speed - v))
    return x, y, math.atan2(math.sin(yaw), math.cos(yaw)), v


def find_car(session, domain, store, odom_topic, command_topics, deadline):
    """The car's liveliness tokens: waits until a node, an MS on the odometry and an MP on
    each command topic are there, with rosbags' types and hashes."""
    want = {
        ("MS", mangle(odom_topic), dds_name(ODOMETRY), store.hash_rihs01(ODOMETRY)),
        *{("MP", mangle(t), dds_name(ty), store.hash_rihs01(ty)) for t, ty in command_topics},
    }
    seen = set()
    while time.monotonic() < deadline:
        seen = {str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{domain}/**", timeout=2.0) if r.ok}
        found = set()
        nodes = set()
        for key in seen:
            parts = key.split("/")
            if len(parts) == 9 and parts[5] == "NN":
                nodes.add(parts[8])
            if len(parts) == 13 and parts[8] != "ros2_car":
                kind, topic, ty, hsh, qos = parts[5], parts[9], parts[10], parts[11], parts[12]
                if len(qos.split(":")) == 6 and (kind, topic, ty, hsh) in want:
                    found.add((kind, topic, ty, hsh))
        if found == want and "llpm_car" in nodes:
            return sorted(seen)
        time.sleep(0.1)
    raise SystemExit(f"ros2_car: the car's tokens did not appear; saw {sorted(seen)}, want {sorted(want)}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--connect", action="append", required=True, help="the Zenoh router")
    p.add_argument("--domain", type=int, default=0)
    p.add_argument("--odom", default="/odom")
    p.add_argument("--drive", default="/drive")
    p.add_argument("--cmd-vel", default="/cmd_vel", help="'' for none")
    p.add_argument("--path", default="path-ii")
    p.add_argument("--period", type=float, default=DT_S, help="wall seconds per reading")
    p.add_argument("--until-end", action="store_true")
    p.add_argument("--end-radius", type=float, default=0.15)
    p.add_argument("--max-readings", type=int, default=600)
    p.add_argument("--hostile", type=int, default=0, choices=range(0, 4))
    p.add_argument("--wait-car", type=float, default=60.0)
    p.add_argument("--summary", type=Path)
    args = p.parse_args(argv)

    store = typestore()
    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("connect/endpoints", json.dumps(args.connect))
    config.insert_json5("listen/endpoints", json.dumps([]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    zid = str(session.zid())
    domain = args.domain
    node = f"@ros2_lv/{domain}/{zid}/0/0/NN/%/%/ros2_car"
    tokens = [session.liveliness().declare_token(node)]

    def entity(eid, kind, topic, ros_type):
        h = store.hash_rihs01(ros_type)
        return f"@ros2_lv/{domain}/{zid}/0/{eid}/{kind}/%/%/ros2_car/{mangle(topic)}/{dds_name(ros_type)}/{h}/::,10:,:,:,,"

    checks, gids = Checks(), {}
    commands = Commands(store, checks, gids)
    command_topics = [(args.drive, DRIVE)] + ([(args.cmd_vel, TWIST)] if args.cmd_vel else [])
    subs = []
    for eid, (topic, ty) in enumerate(command_topics, start=2):
        key = topic_key(domain, topic, ty, store.hash_rihs01(ty))
        handler = commands.on_drive if ty == DRIVE else commands.on_twist
        subs.append(session.declare_subscriber(key, handler))
        tokens.append(session.liveliness().declare_token(entity(eid, "MS", topic, ty)))
    odom_key = topic_key(domain, args.odom, ODOMETRY, store.hash_rihs01(ODOMETRY))
    odom_token = entity(1, "MP", args.odom, ODOMETRY)
    tokens.append(session.liveliness().declare_token(odom_token))
    publisher = session.declare_publisher(odom_key)
    gid = hashlib.sha256(odom_token.encode()).digest()[:16]

    car_tokens = find_car(session, domain, store, args.odom, command_topics,
                          time.monotonic() + args.wait_car)

    seq = 0

    def put(payload: bytes, attach: bool = True):
        nonlocal seq
        seq += 1
        att = z_serialize((Int64(seq), Int64(time.time_ns()), gid)) if attach else None
        publisher.put(payload, attachment=att)

    # Malformed odometry the car must drop: no attachment, a cut message, a NaN pose.
    now = time.time_ns()
    hostile = [
        (odometry(store, 0.0, 0.0, 0.0, 0.0, now), False),
        (odometry(store, 0.0, 0.0, 0.0, 0.0, now)[:100], True),
        (odometry(store, float("nan"), 0.0, 0.0, 0.0, now), True),
    ]
    for payload, attach in hostile[: args.hostile]:
        put(payload, attach)
        time.sleep(0.01)

    path = load_path(args.path)
    pose = (path[0][0], path[0][1], math.atan2(path[1][1] - path[0][1], path[1][0] - path[0][0]), 0.0)
    readings, max_lat, reached = 0, 0.0, False
    next_at = time.monotonic()
    while readings < args.max_readings:
        command = commands.newest()
        dead = command is not None and time.monotonic() - command[3] > 2 * args.period
        if readings > 0:
            pose = step(pose, command, dead)
        x, y, yaw, v = pose
        with commands.lock:
            commands.last_v = v
        put(odometry(store, x, y, yaw, v, time.time_ns()))
        readings += 1
        max_lat = max(max_lat, lateral(path, x, y))
        if args.until_end and math.hypot(x - path[-1][0], y - path[-1][1]) <= args.end_radius:
            reached = True
            break
        next_at += args.period
        time.sleep(max(0.0, next_at - time.monotonic()))
    time.sleep(2 * args.period)
    paired = commands.pair_twists()
    summary = {
        "readings_sent": readings, "hostile_sent": args.hostile, "reached_end": reached,
        "max_lateral_m": max_lat, "commands": commands.counts, "twists_paired": paired,
        "first_drive": commands.first_drive, "car_tokens": car_tokens,
        "command_gids": {k: v.hex() for k, v in gids.items()}, "errors": checks.errors,
        "odometry_key": odom_key,
    }
    text = json.dumps(summary, indent=2)
    if args.summary:
        args.summary.write_text(text + "\n")
    print(text)
    for t in tokens:
        t.undeclare()
    session.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
