#!/usr/bin/env python3
# Run (a Python with eclipse-zenoh==1.10.0, e.g. the tests' venv <target>/py-venv/bin/python3):
#   python3 tools/car_bridge_selftest.py --llpm target/release/llpm
# (--llpm defaults to $LLPM_BIN, else target/release/llpm, else target/debug/llpm.)
"""Self-test of tools/car_bridge.py.

1. Model parity: `llpm sim replay` (the Rust simulator) and the bridge's model, fed the same
   actions from the same state, agree on x, y, yaw, v to 1e-9 over 48 steps that brake to a
   standstill, reach the speed limit, clip both actuators and wrap the heading past +-pi; and
   deliberately wrong models (other wheelbase, a missing limit or wrap, one sub-step) fail it.
2. Wire: both messages round-trip and have the documented layout; wrong sizes, magics,
   formats and non-finite numbers are rejected.
3. Zenoh loopback: the bridge as a subprocess, driven by a session playing the car runtime;
   the readings, the operator's estop/resume, and the summary's counts (malformed commands
   rejected) are checked; the car driven to the end of path II with --until-end; a SIGTERM;
   no car at all; and mutual TLS with `llpm certs` files.

Prints one line per test and `N passed, M failed`; exits non-zero on a failure.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import zenoh

TOOLS = Path(__file__).resolve().parent
REPO = TOOLS.parent
sys.path.insert(0, str(TOOLS))
import car_bridge as cb  # noqa: E402

BRIDGE = TOOLS / "car_bridge.py"
CONFIG = REPO / "configs" / "car-hardware-ii.toml"
PARAMS = cb.CarParams()
TOL = 1e-9


# --- helpers --------------------------------------------------------------------------------


def f32(value: float) -> float:
    """`value` rounded to the nearest f32 (the replay reads actions as f32)."""
    return struct.unpack("<f", struct.pack("<f", value))[0]


def pure_pursuit(pose, polyline: cb.Polyline, speed: float = 0.55, lookahead: float = 0.35):
    """(accel, steer) in physical units steering the rear axle towards the point `lookahead`
    ahead on the polyline, at `speed` (slowing down near the end)."""
    x, y, yaw, v = pose
    progress, *_ = polyline.project(x, y)
    tx, ty = polyline.point_at(progress + lookahead)
    alpha = math.atan2(ty - y, tx - x) - yaw
    steer = math.atan2(2.0 * PARAMS.wheelbase_m * math.sin(alpha), lookahead)
    remaining = polyline.length - progress
    target = min(speed, max(0.05, 0.8 * remaining)) if remaining < 1.0 else speed
    return 2.0 * (target - v), steer


def free_port() -> int:
    """A TCP port on 127.0.0.1 that is free right now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def session_config(endpoint: str, tls=None) -> zenoh.Config:
    """The config of the session playing the car runtime: peer, connecting to `endpoint`
    only, no scouting; with `tls = (ca, cert, key)` mutual TLS."""
    settings = [
        ("mode", "peer"),
        ("listen/endpoints", []),
        ("connect/endpoints", [endpoint]),
        ("scouting/multicast/enabled", False),
        ("scouting/gossip/enabled", False),
    ]
    if tls is not None:
        ca, cert, key = (str(p) for p in tls)
        settings += [
            ("transport/link/tls/root_ca_certificate", ca),
            ("transport/link/tls/listen_certificate", cert),
            ("transport/link/tls/listen_private_key", key),
            ("transport/link/tls/connect_certificate", cert),
            ("transport/link/tls/connect_private_key", key),
            ("transport/link/tls/enable_mtls", True),
            ("transport/link/tls/verify_name_on_connect", True),
        ]
    return cb.zenoh_config(settings)


class BridgeProcess:
    """car_bridge.py as a subprocess, its stderr in a file."""

    def __init__(self, workdir: Path, *args: str):
        self.stderr_path = workdir / f"bridge-{time.monotonic_ns()}.stderr"
        self.summary_path = workdir / f"summary-{time.monotonic_ns()}.json"
        self._stderr = open(self.stderr_path, "w")
        cmd = [sys.executable, str(BRIDGE), *args, "--summary", str(self.summary_path)]
        self.proc = subprocess.Popen(cmd, stderr=self._stderr, stdout=subprocess.DEVNULL)

    def stderr(self) -> str:
        """What the bridge wrote to stderr so far."""
        return self.stderr_path.read_text()

    def wait_started(self, timeout: float = 20.0) -> None:
        """Waits for the bridge's start line (its session is open and listening)."""
        deadline = time.monotonic() + timeout
        while "publishing" not in self.stderr():
            assert self.proc.poll() is None, f"bridge exited early:\n{self.stderr()}"
            assert time.monotonic() < deadline, f"bridge did not start:\n{self.stderr()}"
            time.sleep(0.02)

    def finish(self, timeout: float = 60.0):
        """Waits for the exit; returns (exit code, summary dict)."""
        try:
            code = self.proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
            raise AssertionError(f"bridge did not exit in {timeout} s:\n{self.stderr()}")
        self._stderr.close()
        summary = json.loads(self.summary_path.read_text()) if self.summary_path.exists() else None
        return code, summary

    def kill(self) -> None:
        """Ends the process if it still runs."""
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()
        self._stderr.close()


class FakeCar:
    """A zenoh session playing the car runtime: records readings and control words, and
    answers each reading with `answer(reading)` -> list of command payloads."""

    def __init__(self, car_id: int, config: zenoh.Config, answer):
        sensors, command, control = cb.keys(car_id)
        self.readings = []
        self.controls = []  # (word, readings received before it)
        self.errors = []
        self.lock = threading.Lock()
        self.answer = answer
        self.command_key = command
        self.session = zenoh.open(config)
        self.session.declare_subscriber(control, self._on_control)
        self.session.declare_subscriber(sensors, self._on_reading)

    def _on_reading(self, sample) -> None:
        try:
            reading = cb.unpack_reading(sample.payload.to_bytes())
        except cb.WireError as e:
            self.errors.append(str(e))
            return
        with self.lock:
            self.readings.append(reading)
        for payload in self.answer(reading):
            self.session.put(self.command_key, payload)

    def _on_control(self, sample) -> None:
        with self.lock:
            self.controls.append((sample.payload.to_string(), len(self.readings)))

    def wait_readings(self, n: int, timeout: float = 20.0) -> None:
        """Waits until `n` readings arrived."""
        deadline = time.monotonic() + timeout
        while len(self.readings) < n and time.monotonic() < deadline:
            time.sleep(0.01)

    def close(self) -> None:
        """Closes the session."""
        self.session.close()


def command(seq: int, sensor_seq: int, accel: float, steer: float, flags: int = 0) -> bytes:
    """A command payload."""
    return cb.pack_command(cb.Command(seq, sensor_seq, accel, steer, flags))


def close(a, b, tol: float = TOL) -> bool:
    """Whether two poses agree entry by entry within `tol`."""
    return all(abs(p - q) <= tol for p, q in zip(a, b))


# --- 1. model parity ------------------------------------------------------------------------

PARITY_STEPS = 48
PARITY_START = (0.0, 0.02, 0.05, 0.1)


def parity_actions():
    """48 normalised actions (f32 values) from the start state: a brake to standstill (clipped
    accel), full acceleration to the speed limit (clipped), then pure pursuit around the first
    bend of path II with steering perturbations and clipped steering pulses."""
    polyline = cb.Polyline(cb.read_waypoints(cb.PATHS_DIR / "path-ii.csv"))
    pose = PARITY_START
    actions = []
    for k in range(PARITY_STEPS):
        accel, steer = pure_pursuit(pose, polyline)
        ua, us = accel / PARAMS.max_accel_mps2, steer / PARAMS.max_steer_rad
        if k == 0:
            ua, us = -1.5, 0.0
        elif k == 1:
            ua, us = -1.0, 2.0
        elif k <= 5:
            ua = 3.0
        if k % 5 == 3:
            us += 0.25 * math.sin(k)
        if k in (9, 23, 37):
            us = 1.25 if us >= 0 else -1.25
        ua, us = f32(ua), f32(us)
        actions.append((ua, us))
        pose = cb.integrate(pose, ua * PARAMS.max_accel_mps2, us * PARAMS.max_steer_rad)
    return actions


def rust_replay(llpm: Path, workdir: Path, actions):
    """The states [(x, y, yaw, v)] of `llpm sim replay` from PARITY_START, start row first."""
    state = workdir / "state.csv"
    state.write_text("x,y,yaw,v,step,path_index\n" + ",".join(map(repr, PARITY_START)) + ",0,0\n")
    actions_csv = workdir / "actions.csv"
    actions_csv.write_text(
        "accel,steer\n" + "".join(f"{a!r},{s!r}\n" for a, s in actions)
    )
    out = workdir / "replay.csv"
    cmd = [str(llpm), "sim", "replay", "--config", str(CONFIG), "--seed", "0",
           "--state", str(state), "--actions", str(actions_csv), "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, f"{cmd} failed:\n{done.stderr}"
    with open(out, newline="") as f:
        rows = list(csv.DictReader(f))
    return [tuple(float(r[f"state.{n}"]) for n in ("x", "y", "yaw", "v")) for r in rows]


def python_replay(actions, params: cb.CarParams = PARAMS):
    """The bridge model's states for `actions` (normalised, scaled without clipping so that
    the model's own limits act), start state first."""
    poses = [PARITY_START]
    for ua, us in actions:
        poses.append(cb.integrate(poses[-1], ua * 0.5, us * 0.45, params))
    return poses


def max_error(a, b) -> float:
    """The largest entry difference of two state lists of the same length."""
    assert len(a) == len(b), f"{len(a)} states vs {len(b)}"
    return max(abs(p - q) for s, t in zip(a, b) for p, q in zip(s, t))


def test_model_matches_the_rust_simulator(ctx):
    actions = parity_actions()
    rust = rust_replay(ctx.llpm, ctx.workdir, actions)
    assert len(rust) == PARITY_STEPS + 1, (
        f"the replay stopped after {len(rust) - 1} of {PARITY_STEPS} steps (left the track?)"
    )
    assert close(rust[0], PARITY_START, 0.0), f"start {rust[0]}"
    # The trace covers what the model must get right.
    assert any(v == 0.0 for *_, v in rust[1:3]), "no standstill"
    assert any(v == PARAMS.max_speed_mps for *_, v in rust), "speed limit never reached"
    assert any(abs(a) > 1 for a, _ in actions) and any(abs(s) > 1 for _, s in actions)
    yaws = [yaw for _, _, yaw, _ in rust]
    assert any(y > 3.0 for y in yaws) and any(y < -3.0 for y in yaws), "heading never wrapped"
    err = max_error(python_replay(actions), rust)
    assert err <= TOL, f"the Python model differs from the Rust one by {err}"
    ctx.note(f"max |python - rust| = {err:.3g} over {PARITY_STEPS} steps")


def test_wrong_models_fail_the_parity_check(ctx):
    actions = parity_actions()
    rust = rust_replay(ctx.llpm, ctx.workdir, actions)
    inf = math.inf
    mutants = {
        "wheelbase 0.27 m": cb.CarParams(wheelbase_m=0.27),
        "no steering limit": cb.CarParams(max_steer_rad=inf),
        "no acceleration limit": cb.CarParams(max_accel_mps2=inf),
        "no speed limit": cb.CarParams(max_speed_mps=inf),
        "one sub-step": cb.CarParams(substeps=1),
        "no heading wrap": None,
    }
    for name, params in mutants.items():
        if params is None:
            wrap = cb.wrap_angle
            cb.wrap_angle = lambda a: a
            try:
                err = max_error(python_replay(actions), rust)
            finally:
                cb.wrap_angle = wrap
        else:
            err = max_error(python_replay(actions, params), rust)
        assert err > 1e-6, f"the parity check misses a model with {name} (error {err})"


def test_wrap_angle_convention(ctx):
    pi = math.pi
    assert cb.wrap_angle(pi) == -pi, "pi wraps to -pi as in Rust ([-pi, pi))"
    assert cb.wrap_angle(-pi) == -pi
    assert cb.wrap_angle(0.0) == 0.0
    assert abs(cb.wrap_angle(3 * pi / 2) + pi / 2) < 1e-15
    assert abs(cb.wrap_angle(-3 * pi / 2) - pi / 2) < 1e-15
    assert abs(cb.wrap_angle(7.0) - (7.0 - 2 * pi)) < 1e-15


# --- 2. wire format -------------------------------------------------------------------------


def test_wire_round_trip_and_layout(ctx):
    reading = cb.Reading(7, 1_700_000_000_123_456_789, 1.5, -2.25, -3.0, 0.3)
    payload = cb.pack_reading(reading)
    assert len(payload) == 56 and payload[:4] == b"LLCS"
    assert int.from_bytes(payload[:4], "little") == 0x5343_4C4C
    assert payload == struct.pack("<4sIQQdddd", b"LLCS", 1, 7, reading.stamp_ns,
                                  1.5, -2.25, -3.0, 0.3)
    assert cb.unpack_reading(payload) == reading
    cmd = cb.Command(12, 11, 0.2, -0.1, cb.FLAG_STOP)
    payload = cb.pack_command(cmd)
    assert len(payload) == 48 and payload[:4] == b"LLCC"
    assert payload == struct.pack("<4sIQQddII", b"LLCC", 1, 12, 11, 0.2, -0.1, 1, 0)
    assert cb.unpack_command(payload) == cmd and cb.unpack_command(payload).stop
    assert cb.applied_controls(None) == (0.0, 0.0)
    assert cb.applied_controls(cmd) == (-0.5, 0.0), "STOP brakes fully and steers straight"
    assert cb.applied_controls(cb.Command(1, 0, 9.0, -9.0)) == (9.0, -9.0)


def test_wire_rejects_malformed_messages(ctx):
    good = command(1, 0, 0.2, 0.1)
    bad = {
        "short": good[:-1],
        "long": good + b"\0",
        "empty": b"",
        "sensors magic": b"LLCS" + good[4:],
        "format 2": good[:4] + struct.pack("<I", 2) + good[8:],
        "NaN accel": command(1, 0, math.nan, 0.1),
        "infinite steer": command(1, 0, 0.2, -math.inf),
    }
    for name, payload in bad.items():
        try:
            cb.unpack_command(payload)
        except cb.WireError:
            continue
        raise AssertionError(f"a command with {name} was accepted")
    reading = cb.pack_reading(cb.Reading(0, 0, 0.0, 0.0, 0.0, 0.0))
    for payload in (reading[:-1], b"LLCC" + reading[4:],
                    cb.pack_reading(cb.Reading(0, 0, math.nan, 0.0, 0.0, 0.0))):
        try:
            cb.unpack_reading(payload)
        except cb.WireError:
            continue
        raise AssertionError("a malformed reading was accepted")


# --- 3. zenoh -------------------------------------------------------------------------------


def test_loopback_readings_commands_and_summary(ctx):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    bridge = BridgeProcess(ctx.workdir, "--car", "7", "--listen", endpoint, "--period", "0.02",
                           "--max-readings", "20", "--estop-after", "10", "--resume-after", "15")
    malformed = [b"nonsense", b"LLCS" + command(0, 3, 0.2, 0.1)[4:], command(0, 3, math.nan, 0.1)]
    cycle = [0]

    def answer(reading):
        out = []
        if reading.seq == 3:
            out += malformed
        if reading.seq == 4:  # superseded by the regular answer right after it
            out.append(command(cycle[0], reading.seq, 0.0, 0.0, cb.FLAG_STOP))
        out.append(command(cycle[0], reading.seq, 0.2, 0.1))
        cycle[0] += 1
        return out

    try:
        bridge.wait_started()
        car = FakeCar(7, session_config(endpoint), answer)
        code, summary = bridge.finish()
        car.close()
    finally:
        bridge.kill()
    assert code == 0, f"exit {code}:\n{bridge.stderr()}"
    assert not car.errors, car.errors
    assert [r.seq for r in car.readings] == list(range(20)), [r.seq for r in car.readings]
    stamps = [r.stamp_ns for r in car.readings]
    assert stamps == sorted(stamps) and abs(stamps[0] / 1e9 - time.time()) < 60
    # Each reading is the model's step from the previous one with the answer (0.2, 0.1); on a
    # busy machine an answer may miss its period, and the bridge then holds the previous
    # command: (0, 0) before the first one, and the STOP if the tick fell between the STOP
    # and the answer that supersedes it.
    poses = [(r.x, r.y, r.yaw, r.v) for r in car.readings]
    assert poses[0] == cb.start_pose(cb.read_waypoints(cb.PATHS_DIR / "path-ii.csv"))
    assert poses[0] == (0.0, 0.0, 0.0, 0.0)
    answered = 0
    for k in range(1, len(poses)):
        candidates = [(0.2, 0.1), (0.0, 0.0), (-0.5, 0.0)]
        fits = [c for c in candidates if close(cb.integrate(poses[k - 1], *c), poses[k], 1e-12)]
        assert fits, f"reading {k} {poses[k]} is no model step from reading {k - 1}"
        answered += fits[0] == (0.2, 0.1)
    assert answered >= 15, f"only {answered} of 19 steps used the answers: {summary}"
    if summary["periods_without_new_command"]:
        ctx.note(f"{summary['periods_without_new_command']} periods without a new command")
    last = car.readings[-1]
    final = summary["final_pose"]
    assert (final["x"], final["y"], final["yaw"], final["v"]) == (last.x, last.y, last.yaw, last.v)
    assert summary["readings_sent"] == 20
    assert summary["commands_received"] == 21, summary  # 20 answers and the STOP
    assert summary["commands_rejected"] == 3, summary
    assert summary["stop_commands"] == 1, summary
    assert summary["stop_reason"] == "max readings"
    assert summary["control_sent"] == [{"word": "estop", "after_readings": 10},
                                       {"word": "resume", "after_readings": 15}], summary
    # Zenoh orders messages per key, not across keys: a word may overtake the reading before it.
    assert [w for w, _ in car.controls] == ["estop", "resume"], car.controls
    assert abs(car.controls[0][1] - 10) <= 1 and abs(car.controls[1][1] - 15) <= 1, car.controls
    assert "rejected command #3" in bridge.stderr(), bridge.stderr()
    assert "llpm/car/7/sensors" in bridge.stderr() and "llpm/car/7/command" in bridge.stderr()


def test_until_end_drives_path_ii_to_its_end(ctx):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    bridge = BridgeProcess(ctx.workdir, "--car", "2", "--listen", endpoint, "--path", "path-ii",
                           "--start-lateral", "0.05", "--period", "0.02", "--until-end",
                           "--max-readings", "400")
    polyline = cb.Polyline(cb.read_waypoints(cb.PATHS_DIR / "path-ii.csv"))

    def answer(reading):
        accel, steer = pure_pursuit((reading.x, reading.y, reading.yaw, reading.v), polyline)
        return [command(reading.seq, reading.seq, accel, steer)]

    try:
        bridge.wait_started()
        car = FakeCar(2, session_config(endpoint), answer)
        code, summary = bridge.finish()
        car.close()
    finally:
        bridge.kill()
    assert code == 0, f"exit {code}:\n{bridge.stderr()}"
    assert summary["reached_end"] and summary["stop_reason"] == "reached end", summary
    assert summary["readings_sent"] < 400
    assert summary["odometer_m"] >= 0.8 * summary["path_length_m"]
    assert summary["distance_to_end_m"] < 0.2, summary
    assert summary["progress_m"] > summary["path_length_m"] - 0.2, summary
    # Starts 0.05 m off the path; late answers (a busy machine) make the car swerve more.
    assert 0.04 < summary["max_lateral_m"] < 0.4, summary
    ctx.note(f"{summary['readings_sent']} readings, {summary['odometer_m']:.2f} m driven, "
             f"max lateral {summary['max_lateral_m']:.3f} m")


def test_sigterm_writes_the_summary(ctx):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    bridge = BridgeProcess(ctx.workdir, "--car", "3", "--listen", endpoint, "--period", "0.02")
    try:
        bridge.wait_started()
        car = FakeCar(3, session_config(endpoint), lambda r: [command(r.seq, r.seq, 0.5, 0.0)])
        car.wait_readings(5)
        bridge.proc.send_signal(signal.SIGTERM)
        code, summary = bridge.finish()
        car.close()
    finally:
        bridge.kill()
    assert code == 0, f"exit {code}:\n{bridge.stderr()}"
    assert summary["stop_reason"] == "SIGTERM", summary
    assert summary["readings_sent"] >= 5 and summary["final_pose"]["v"] > 0, summary


def test_no_car_and_bad_options(ctx):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    bridge = BridgeProcess(ctx.workdir, "--listen", endpoint, "--wait-car", "0.3")
    code, summary = bridge.finish()
    assert code == 3 and summary["readings_sent"] == 0, (code, summary, bridge.stderr())
    assert "no car subscribed" in bridge.stderr()
    tls_dir = ctx.workdir / "nowhere"
    for args in (["--listen", "tls/127.0.0.1:1"],  # tls/ without --tls-dir
                 ["--listen", endpoint, "--tls-dir", str(tls_dir)]):  # tcp/ with TLS
        bridge = BridgeProcess(ctx.workdir, *args)
        code, _ = bridge.finish()
        assert code == 2, (args, code, bridge.stderr())


def test_mutual_tls_with_llpm_certs(ctx):
    certs = ctx.workdir / "certs"
    done = subprocess.run([str(ctx.llpm), "certs", str(certs), "--car", "5"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    endpoint = f"tls/127.0.0.1:{free_port()}"
    bridge = BridgeProcess(ctx.workdir, "--car", "5", "--listen", endpoint, "--tls-dir",
                           str(certs), "--period", "0.02", "--max-readings", "5")
    # The fake car presents the learner's certificate: any certificate of the CA will do here.
    tls = (certs / "ca.pem", certs / "learner.pem", certs / "learner.key")
    try:
        bridge.wait_started()
        car = FakeCar(5, session_config(endpoint, tls), lambda r: [command(r.seq, r.seq, 0.1, 0)])
        code, summary = bridge.finish()
        car.close()
    finally:
        bridge.kill()
    assert code == 0, f"exit {code}:\n{bridge.stderr()}"
    assert [r.seq for r in car.readings] == list(range(5)), car.readings
    assert summary["commands_received"] == 5, summary
    assert "with mutual TLS" in bridge.stderr()


# --- runner ---------------------------------------------------------------------------------


class Context:
    """What the tests share: the llpm binary, a scratch directory, notes to print."""

    def __init__(self, llpm: Path, workdir: Path):
        self.llpm = llpm
        self.workdir = workdir
        self.notes = []

    def note(self, text: str) -> None:
        """A line printed after the test's result."""
        self.notes.append(text)


def find_llpm(given: str | None) -> Path:
    """The llpm binary: --llpm, $LLPM_BIN, or the repository's release or debug build."""
    candidates = [given, os.environ.get("LLPM_BIN"),
                  REPO / "target" / "release" / "llpm", REPO / "target" / "debug" / "llpm"]
    for c in candidates:
        if c and Path(c).is_file():
            return Path(c)
    sys.exit("car_bridge_selftest: no llpm binary (give --llpm PATH or set LLPM_BIN)")


def main() -> int:
    """Runs every test; returns 0 if all passed."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--llpm", help="the llpm binary (for `sim replay` and `certs`)")
    p.add_argument("-k", metavar="WORD", help="only the tests whose name contains WORD")
    args = p.parse_args()
    llpm = find_llpm(args.llpm)
    tests = [(name, f) for name, f in globals().items()
             if name.startswith("test_") and callable(f) and (not args.k or args.k in name)]
    passed = failed = 0
    with tempfile.TemporaryDirectory(prefix="car-bridge-selftest-") as tmp:
        for name, test in tests:
            workdir = Path(tmp) / name
            workdir.mkdir()
            ctx = Context(llpm, workdir)
            try:
                test(ctx)
            except Exception as e:  # noqa: BLE001 - report every failure, go on
                failed += 1
                print(f"FAIL {name}: {type(e).__name__}: {e}", flush=True)
                continue
            passed += 1
            print(f"ok   {name}" + "".join(f"\n       {n}" for n in ctx.notes), flush=True)
    print(f"{passed} passed, {failed} failed")
    return 0 if failed == 0 and passed > 0 else 1


if __name__ == "__main__":
    sys.exit(main())
