#!/usr/bin/env python3
"""car_bridge: a simulated robot car on Zenoh, for the Rust car runtime `llpm car --backend zenoh`.

The bridge plays the vehicle side of the car protocol: it owns a kinematic bicycle model with
the small robot car's ("hardware") parameters, publishes what the car's sensors would read,
and applies the accelerations and steering angles the car runtime sends back. It is the
template for a vehicle written in something other than Rust: drive real actuators instead of
`trajectory()` and publish the real sensors' pose, and the runtime sees the same messages.

Run (with a Python that has eclipse-zenoh 1.10.0):

    python3 tools/car_bridge.py --car 1 --listen tcp/127.0.0.1:7447 --path path-ii
    llpm car --backend zenoh ...   # connects to it

Wire format (little-endian, fixed size; `ID` is the car id in decimal):

  llpm/car/<ID>/sensors   bridge -> car, one per control period, 56 bytes:
      magic b"LLCS" (u32 0x5343_4c4c), format u32 = 1, seq u64 (strictly increasing: this
      bridge counts up from its start time in microseconds since the UNIX epoch, so that a
      restarted bridge goes on above its last reading; the car drops a reading whose seq is
      not above the last one it took), stamp_ns u64 (sample time, ns since the UNIX epoch;
      the car drops a reading further than [car] max_reading_age_s, default one period, from
      its own clock), x f64 (m), y f64 (m),
      yaw f64 (rad, wrapped like the Rust simulator's wrap_angle: [-pi, pi)), v f64 (m/s)
      struct '<4sIQQdddd'
  llpm/car/<ID>/command   car -> bridge, 48 bytes:
      magic b"LLCC", format u32 = 1, seq u64 (the car's cycle), sensor_seq u64 (the reading
      it answers), accel f64 (m/s^2, before limits), steer f64 (rad, before limits),
      flags u32 (bit 0 STOP: full brake, steer straight, accel/steer ignored), reserved u32 = 0
      struct '<4sIQQddII'
      Anything of another size, magic or format, or with a non-finite number, is rejected:
      counted, logged to stderr and ignored.
  (llpm/car/<ID>/control is the operator's, `llpm car-control`: signed records, not the
  vehicle's business.)

Before reading 0 the bridge waits (--wait-car, default 60 s) until the car runtime subscribes
to the sensors key. Then, each period, it applies the newest command received since the
previous reading (holding the last one if none came; before the first command a = 0,
delta = 0), integrates one control period dt of the model and publishes the reading. Reading 0
is the start pose. The dead-man rule: when no command came for 2 periods (the car runtime, its
link or its computer is gone) the bridge applies STOP — full brake, wheels straight — until
commands come again; every bridge must do the same (docs/architecture.md, "The robot car"). The model runs faster than real time when --period < --dt (it always
integrates dt per reading). It stops after --max-readings, at the path's end (--until-end),
or on SIGINT/SIGTERM, writes the --summary JSON and exits 0 (2: bad options or no session,
3: no car subscribed in time).

Before the first command a = 0, delta = 0 (the model starts at rest).
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import struct
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import zenoh

SENSORS_MAGIC = b"LLCS"
COMMAND_MAGIC = b"LLCC"
WIRE_FORMAT = 1
SENSORS = struct.Struct("<4sIQQdddd")
COMMAND = struct.Struct("<4sIQQddII")
FLAG_STOP = 1

PATHS_DIR = Path(__file__).resolve().parent.parent / "sim" / "data" / "paths"

# How many rejected commands are logged one by one (all are counted).
REJECTIONS_LOGGED = 20


# --- the car model --------------------------------------------------------------------------


@dataclass(frozen=True)
class CarParams:
    """Vehicle parameters; the defaults are `CarParams::hardware` of sim/src/car/config.rs."""

    dt_s: float = 0.5
    substeps: int = 5
    wheelbase_m: float = 0.26
    max_steer_rad: float = 0.45
    max_accel_mps2: float = 0.5
    max_speed_mps: float = 0.8


def wrap_angle(a: float) -> float:
    """Wraps an angle into [-pi, pi) exactly as the Rust simulator's `wrap_angle` in
    sim/src/car/spline.rs: `(a + PI).rem_euclid(TAU) - PI`, where `rem_euclid` is the C fmod
    plus the divisor when the remainder is negative."""
    r = math.fmod(a + math.pi, math.tau)
    if r < 0.0:
        r += math.tau
    return r - math.pi


def clamp(value: float, low: float, high: float) -> float:
    """`value` limited to [low, high] (Rust's f64::clamp for non-NaN values)."""
    return low if value < low else high if value > high else value


def trajectory(pose, accel: float, steer: float, params: CarParams = CarParams()):
    """The poses after each explicit-Euler sub-step of one control period from
    `pose = (x, y, yaw, v)` with commanded `accel` (m/s^2) and `steer` (rad), which are first
    clipped to the actuator limits. The last entry is the pose after the period. Same
    operations in the same order as `Car::integrate` in sim/src/car/env.rs."""
    accel = clamp(accel, -params.max_accel_mps2, params.max_accel_mps2)
    steer = clamp(steer, -params.max_steer_rad, params.max_steer_rad)
    h = params.dt_s / params.substeps
    x, y, yaw, v = pose
    poses = []
    for _ in range(params.substeps):
        x += v * math.cos(yaw) * h
        y += v * math.sin(yaw) * h
        yaw += v / params.wheelbase_m * math.tan(steer) * h
        yaw = wrap_angle(yaw)
        v = clamp(v + accel * h, 0.0, params.max_speed_mps)
        poses.append((x, y, yaw, v))
    return poses


def integrate(pose, accel: float, steer: float, params: CarParams = CarParams()):
    """The pose `(x, y, yaw, v)` after one control period (see `trajectory`)."""
    return trajectory(pose, accel, steer, params)[-1]


# --- the wire format ------------------------------------------------------------------------


class WireError(ValueError):
    """A message that does not follow the wire format."""


@dataclass(frozen=True)
class Reading:
    """One sensors message."""

    seq: int
    stamp_ns: int
    x: float
    y: float
    yaw: float
    v: float


@dataclass(frozen=True)
class Command:
    """One command message."""

    seq: int
    sensor_seq: int
    accel: float
    steer: float
    flags: int = 0

    @property
    def stop(self) -> bool:
        """Whether the STOP flag is set."""
        return bool(self.flags & FLAG_STOP)


def pack_reading(r: Reading) -> bytes:
    """The 56-byte sensors message of `r`."""
    return SENSORS.pack(SENSORS_MAGIC, WIRE_FORMAT, r.seq, r.stamp_ns, r.x, r.y, r.yaw, r.v)


def unpack_reading(payload: bytes) -> Reading:
    """Decodes a sensors message; raises WireError if it is not one."""
    _magic, _fmt, *fields = _unpack(SENSORS, payload, SENSORS_MAGIC)
    reading = Reading(*fields)
    _check_finite(reading.x, reading.y, reading.yaw, reading.v)
    return reading


def pack_command(c: Command) -> bytes:
    """The 48-byte command message of `c`."""
    return COMMAND.pack(
        COMMAND_MAGIC, WIRE_FORMAT, c.seq, c.sensor_seq, c.accel, c.steer, c.flags, 0
    )


def unpack_command(payload: bytes) -> Command:
    """Decodes a command message; raises WireError if it is not one (the reserved field and
    unknown flag bits are ignored)."""
    _magic, _fmt, seq, sensor_seq, accel, steer, flags, _reserved = _unpack(
        COMMAND, payload, COMMAND_MAGIC
    )
    _check_finite(accel, steer)
    return Command(seq, sensor_seq, accel, steer, flags)


def _unpack(layout: struct.Struct, payload: bytes, magic: bytes):
    """The fields of `payload`, checked for size, magic and format."""
    if len(payload) != layout.size:
        raise WireError(f"{len(payload)} bytes, expected {layout.size}")
    fields = layout.unpack(payload)
    if fields[0] != magic:
        raise WireError(f"magic {fields[0]!r}, expected {magic!r}")
    if fields[1] != WIRE_FORMAT:
        raise WireError(f"format {fields[1]}, expected {WIRE_FORMAT}")
    return fields


def _check_finite(*values: float) -> None:
    """Raises WireError if a value is NaN or infinite."""
    if not all(math.isfinite(v) for v in values):
        raise WireError(f"non-finite number in {values}")


# Periods without a command after which the bridge brakes (the dead-man rule).
DEAD_MAN_PERIODS = 2
# What the bridge applies under the dead-man rule.
STOP_COMMAND = Command(seq=0, sensor_seq=0, accel=0.0, steer=0.0, flags=FLAG_STOP)


def applied_controls(command: Command | None, params: CarParams = CarParams()):
    """The (accel, steer) the model is driven with for `command`: (0, 0) before any command,
    (-max_accel, 0) for STOP, else the commanded values (clipped later by the model)."""
    if command is None:
        return 0.0, 0.0
    if command.stop:
        return -params.max_accel_mps2, 0.0
    return command.accel, command.steer


# --- the path -------------------------------------------------------------------------------


def read_waypoints(path: Path):
    """The (x, y) waypoints of a path CSV: `x,y` lines, `#` comments and the `x,y` header
    skipped (as sim/src/car/paths.rs reads them)."""
    points = []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#") or line == "x,y":
            continue
        cells = line.split(",")
        try:
            points.append((float(cells[0]), float(cells[1])))
        except (IndexError, ValueError) as e:
            raise ValueError(f"{path}:{number}: not an `x,y` line: {line!r}") from e
    if len(points) < 2:
        raise ValueError(f"{path}: {len(points)} waypoints, expected at least 2")
    return points


def start_pose(waypoints, lateral_m: float = 0.0):
    """At the first waypoint heading towards the second, `lateral_m` to the left, at rest."""
    (x0, y0), (x1, y1) = waypoints[0], waypoints[1]
    yaw = math.atan2(y1 - y0, x1 - x0)
    return (x0 - lateral_m * math.sin(yaw), y0 + lateral_m * math.cos(yaw), yaw, 0.0)


class Polyline:
    """The waypoint polyline, with a projection that follows the car's progress (so that a loop
    whose end overlaps its start is measured along the lap, not by the nearest point)."""

    def __init__(self, waypoints):
        self.points = list(waypoints)
        self.starts = [0.0]  # arc length at each waypoint
        for (ax, ay), (bx, by) in zip(self.points, self.points[1:]):
            self.starts.append(self.starts[-1] + math.hypot(bx - ax, by - ay))
        self.length = self.starts[-1]
        self.hint = 0  # segment of the last projection

    def _segment(self, i: int, x: float, y: float):
        """(t, distance, lateral) of (x, y) against segment i; t unclamped along it, distance to
        its nearest point, lateral signed (positive left)."""
        (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
        dx, dy = bx - ax, by - ay
        seg2 = dx * dx + dy * dy
        t = ((x - ax) * dx + (y - ay) * dy) / seg2 if seg2 > 0 else 0.0
        tc = clamp(t, 0.0, 1.0)
        distance = math.hypot(x - (ax + tc * dx), y - (ay + tc * dy))
        side = dx * (y - ay) - dy * (x - ax)
        return t, distance, math.copysign(distance, side) if side else distance

    def project(self, x: float, y: float):
        """Projects (x, y) onto the segments near the previous projection; returns
        (progress along the polyline in m, signed lateral distance in m, segment, t)."""
        segments = len(self.points) - 1
        best = None
        for i in range(max(0, self.hint - 1), min(segments, self.hint + 3)):
            t, distance, lateral = self._segment(i, x, y)
            if best is None or distance < best[1]:
                best = (i, distance, lateral, t)
        i, _, lateral, t = best
        self.hint = i
        seg_len = self.starts[i + 1] - self.starts[i]
        progress = self.starts[i] + clamp(t, 0.0, 1.0) * seg_len
        return progress, lateral, i, t

    def point_at(self, s: float):
        """The point at arc length `s` (clamped to the polyline)."""
        s = clamp(s, 0.0, self.length)
        for i in range(len(self.points) - 1):
            if s <= self.starts[i + 1] or i == len(self.points) - 2:
                seg_len = self.starts[i + 1] - self.starts[i]
                t = (s - self.starts[i]) / seg_len if seg_len > 0 else 0.0
                (ax, ay), (bx, by) = self.points[i], self.points[i + 1]
                return ax + t * (bx - ax), ay + t * (by - ay)
        return self.points[-1]


# --- zenoh ----------------------------------------------------------------------------------


def keys(car_id: int):
    """The (sensors, command, control) key expressions of car `car_id`."""
    root = f"llpm/car/{car_id}"
    return f"{root}/sensors", f"{root}/command", f"{root}/control"


def tls_files(tls_dir: Path, car_id: int):
    """(ca, certificate, key) that `llpm certs DIR --car ID` writes for car `car_id`."""
    return (tls_dir / "ca.pem", tls_dir / f"car-{car_id}.pem", tls_dir / f"car-{car_id}.key")


def zenoh_settings(connect, listen, tls_dir: Path | None, car_id: int):
    """The zenoh config keys and values, as transport/src/net/config.rs and tls.rs set them:
    peer mode, only the given endpoints, no multicast scouting and no gossip; with `tls_dir`,
    mutual TLS with the car's certificate (every endpoint must then be tls/). Raises ValueError
    for a mismatch of endpoints and TLS, or a missing certificate file."""
    for endpoint in list(connect) + list(listen):
        protocol = endpoint.split("/", 1)[0]
        if protocol not in ("tcp", "tls"):
            raise ValueError(f"endpoint {endpoint!r}: expected tcp/<host>:<port> or tls/...")
        if protocol == "tls" and tls_dir is None:
            raise ValueError(f"endpoint {endpoint!r} needs --tls-dir")
        if protocol == "tcp" and tls_dir is not None:
            raise ValueError(f"with --tls-dir every endpoint must be tls/ (got {endpoint!r})")
    settings = [
        ("mode", "peer"),
        ("listen/endpoints", list(listen)),
        ("connect/endpoints", list(connect)),
        ("scouting/multicast/enabled", False),
        ("scouting/gossip/enabled", False),
    ]
    if tls_dir is not None:
        ca, cert, key = tls_files(tls_dir, car_id)
        for f in (ca, cert, key):
            if not f.is_file():
                raise ValueError(f"--tls-dir: {f} is missing (written by `llpm certs`)")
        if key.stat().st_mode & 0o077:
            log(f"warning: {key} is readable by other users; chmod 600 it")
        settings += [
            ("transport/link/tls/root_ca_certificate", str(ca)),
            ("transport/link/tls/listen_certificate", str(cert)),
            ("transport/link/tls/listen_private_key", str(key)),
            ("transport/link/tls/connect_certificate", str(cert)),
            ("transport/link/tls/connect_private_key", str(key)),
            ("transport/link/tls/enable_mtls", True),
            ("transport/link/tls/verify_name_on_connect", True),
        ]
    return settings


def zenoh_config(settings) -> zenoh.Config:
    """A zenoh.Config from (key, value) pairs, each value given as JSON."""
    config = zenoh.Config()
    for key, value in settings:
        config.insert_json5(key, json.dumps(value))
    return config


class CommandInbox:
    """Takes the command messages from zenoh's thread: validates, counts and keeps the newest."""

    def __init__(self):
        self._lock = threading.Lock()
        self._newest = None
        self.received = 0
        self.rejected = 0
        self.stops = 0

    def on_sample(self, sample) -> None:
        """Zenoh subscriber callback."""
        payload = sample.payload.to_bytes()
        try:
            command = unpack_command(payload)
        except WireError as e:
            with self._lock:
                self.rejected += 1
                count = self.rejected
            if count <= REJECTIONS_LOGGED:
                log(f"rejected command #{count} on {sample.key_expr}: {e}")
            elif count == REJECTIONS_LOGGED + 1:
                log("rejecting more commands; the summary counts them")
            return
        with self._lock:
            self.received += 1
            self.stops += command.stop
            self._newest = command

    def take(self):
        """The newest command received since the previous call, or None."""
        with self._lock:
            command, self._newest = self._newest, None
        return command


# --- the bridge -----------------------------------------------------------------------------


def log(message: str) -> None:
    """One line to stderr."""
    print(f"car_bridge: {message}", file=sys.stderr, flush=True)


def parse_args(argv=None):
    """The command line."""
    p = argparse.ArgumentParser(
        description="A simulated robot car on Zenoh for `llpm car --backend zenoh`.",
    )
    p.add_argument("--car", type=int, default=1, metavar="ID", help="car id (default 1)")
    p.add_argument("--connect", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to connect to, e.g. tcp/127.0.0.1:7447 (repeatable)")
    p.add_argument("--listen", action="append", default=[], metavar="ENDPOINT",
                   help="endpoint to listen on (repeatable)")
    p.add_argument("--tls-dir", type=Path, metavar="DIR",
                   help="mutual TLS with DIR/ca.pem, DIR/car-<ID>.pem, DIR/car-<ID>.key "
                        "(`llpm certs DIR --car ID`); endpoints must be tls/")
    p.add_argument("--path", choices=["path-i", "path-ii"], default="path-ii",
                   help="target path whose start the car starts at (default path-ii)")
    p.add_argument("--start-lateral", type=float, default=0.0, metavar="M",
                   help="start this far left of the path (m, default 0)")
    p.add_argument("--period", type=float, default=0.5, metavar="S",
                   help="wall seconds between readings (default 0.5)")
    p.add_argument("--dt", type=float, default=0.5, metavar="S",
                   help="model seconds integrated per reading (default 0.5)")
    p.add_argument("--max-readings", type=int, metavar="N", help="stop after N readings")
    p.add_argument("--until-end", action="store_true",
                   help="stop when the car reaches the last waypoint (within --end-radius, "
                        "after driving 80%% of the polyline's length) or passes it")
    p.add_argument("--end-radius", type=float, default=0.05, metavar="M",
                   help="how close counts as reaching the last waypoint (default 0.05 m)")
    p.add_argument("--wait-car", type=float, default=60.0, metavar="S",
                   help="before reading 0, wait up to S seconds for a subscriber of the "
                        "sensors key (0: start at once; default 60)")
    p.add_argument("--summary", type=Path, metavar="FILE", help="write a JSON summary at exit")
    args = p.parse_args(argv)
    if not args.connect and not args.listen:
        p.error("give --connect and/or --listen endpoints")
    if args.period < 0 or args.dt <= 0 or args.end_radius <= 0:
        p.error("--period must be >= 0, --dt and --end-radius > 0")
    if args.max_readings is not None and args.max_readings < 1:
        p.error("--max-readings must be at least 1")
    return args


class Run:
    """The state of one run: pose, counters and the path measurements of the summary."""

    def __init__(self, waypoints, pose, params: CarParams, end_radius: float):
        self.params = params
        self.end_radius = end_radius
        self.polyline = Polyline(waypoints)
        self.end = waypoints[-1]
        self.pose = pose
        self.readings = 0
        # The first reading's seq: microseconds since the UNIX epoch at the start.
        self.first_seq = time.time_ns() // 1000
        self.periods_without_command = 0
        self.dead_man_stops = 0
        self.odometer = 0.0
        self.progress, lateral, _, _ = self.polyline.project(pose[0], pose[1])
        self.max_lateral = abs(lateral)
        self.reached_end = False
        self.passed_end = False

    def step(self, command: Command | None) -> None:
        """Drives one control period with `command` and updates the measurements."""
        accel, steer = applied_controls(command, self.params)
        previous = self.pose
        last_segment = len(self.polyline.points) - 2
        for pose in trajectory(self.pose, accel, steer, self.params):
            self.odometer += math.hypot(pose[0] - previous[0], pose[1] - previous[1])
            previous = pose
            self.progress, lateral, segment, t = self.polyline.project(pose[0], pose[1])
            self.max_lateral = max(self.max_lateral, abs(lateral))
            if self.odometer >= 0.8 * self.polyline.length:
                if self.distance_to_end(pose) <= self.end_radius:
                    self.reached_end = True
                elif segment == last_segment and t > 1.0:
                    self.passed_end = True
        self.pose = previous

    def distance_to_end(self, pose=None) -> float:
        """Distance of the rear axle to the last waypoint (m)."""
        x, y = (pose or self.pose)[:2]
        return math.hypot(x - self.end[0], y - self.end[1])

    def summary(self, inbox: CommandInbox, reason: str, seconds: float) -> dict:
        """The JSON summary."""
        x, y, yaw, v = self.pose
        return {
            "readings_sent": self.readings,
            "commands_received": inbox.received,
            "commands_rejected": inbox.rejected,
            "stop_commands": inbox.stops,
            "periods_without_new_command": self.periods_without_command,
            "dead_man_stops": self.dead_man_stops,
            "final_pose": {"x": x, "y": y, "yaw": yaw, "v": v},
            "odometer_m": self.odometer,
            "path_length_m": self.polyline.length,
            "progress_m": self.progress,
            "distance_to_end_m": self.distance_to_end(),
            "max_lateral_m": self.max_lateral,
            "reached_end": self.reached_end,
            "stop_reason": reason,
            "seconds": seconds,
        }


def wait_for_car(publisher, timeout: float, stopping) -> bool:
    """Waits up to `timeout` seconds until a subscriber matches `publisher`; True if one did."""
    deadline = time.monotonic() + timeout
    while not stopping():
        if publisher.matching_status.matching:
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.01)
    return False


def main(argv=None) -> int:
    """Runs the bridge; returns the exit code (0 done, 2 bad options, 3 no car subscribed)."""
    args = parse_args(argv)
    params = CarParams(dt_s=args.dt)
    try:
        waypoints = read_waypoints(PATHS_DIR / f"{args.path}.csv")
        settings = zenoh_settings(args.connect, args.listen, args.tls_dir, args.car)
    except (OSError, ValueError) as e:
        log(f"error: {e}")
        return 2
    run = Run(waypoints, start_pose(waypoints, args.start_lateral), params, args.end_radius)
    sensors_key, command_key, _control_key = keys(args.car)

    stop_reason = []  # the signal that asked us to stop

    def on_signal(signum, _frame):
        stop_reason.append(signal.Signals(signum).name)

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)

    zenoh.init_log_from_env_or("error")
    try:
        session = zenoh.open(zenoh_config(settings))
    except zenoh.ZError as e:
        log(f"error: opening the zenoh session: {e}")
        return 2
    inbox = CommandInbox()
    started = time.monotonic()
    reason = "error"
    code = 0
    try:
        subscriber = session.declare_subscriber(command_key, inbox.on_sample)
        publisher = session.declare_publisher(sensors_key)
        log(f"car {args.car} on {args.path}: publishing {sensors_key} every {args.period} s "
            f"(dt {args.dt} s), taking {command_key}; "
            f"listen {args.listen} connect {args.connect}"
            f"{' with mutual TLS' if args.tls_dir else ''}")
        if args.wait_car > 0 and not wait_for_car(
            publisher, args.wait_car, lambda: bool(stop_reason)
        ):
            if stop_reason:
                reason = stop_reason[0]
            else:
                log(f"error: no car subscribed to {sensors_key} within {args.wait_car} s")
                reason, code = "no car", 3
            return code
        started = time.monotonic()
        reason = run_loop(args, run, inbox, publisher, stop_reason, started)
        # Collect the answer to the last reading before counting (it is not applied).
        time.sleep(min(max(args.period, 0.2), 1.0))
        subscriber.undeclare()
        return code
    finally:
        seconds = time.monotonic() - started
        if args.summary is not None:
            summary = run.summary(inbox, reason, seconds)
            args.summary.write_text(json.dumps(summary, indent=2) + "\n")
        log(f"stopped ({reason}) after {run.readings} readings, {inbox.received} commands "
            f"({inbox.rejected} rejected), {run.distance_to_end():.3f} m from the end")
        session.close()


def run_loop(args, run: Run, inbox: CommandInbox, publisher, stop_reason,
             started: float) -> str:
    """Publishes readings every period until a stop condition; returns why it stopped."""
    command = None
    silent = 0
    while True:
        stamp_ns = time.time_ns()
        x, y, yaw, v = run.pose
        seq = run.first_seq + run.readings
        publisher.put(pack_reading(Reading(seq, stamp_ns, x, y, yaw, v)))
        run.readings += 1
        if args.max_readings is not None and run.readings >= args.max_readings:
            return "max readings"
        if args.until_end and run.reached_end:
            return "reached end"
        if args.until_end and run.passed_end:
            return "passed end"
        next_tick = started + run.readings * args.period
        while not stop_reason and (remaining := next_tick - time.monotonic()) > 0:
            time.sleep(min(remaining, 0.05))
        if stop_reason:
            return stop_reason[0]
        newest = inbox.take()
        if newest is None:
            run.periods_without_command += 1
            silent += 1
        else:
            command, silent = newest, 0
        if silent >= DEAD_MAN_PERIODS and command is not None:
            # The dead-man rule: no command for 2 periods, so brake to a standstill.
            command = STOP_COMMAND
            run.dead_man_stops += 1
        run.step(command)


if __name__ == "__main__":
    sys.exit(main())
