#!/usr/bin/env python3
"""Write MuJoCo reference traces for llpm's planar physics engine (run by hand, not by CI).

    pip install mujoco==4.0.1 numpy
    python3 tools/mujoco_reference.py            # writes sim/tests/fixtures/mujoco/*.csv
    python3 tools/mujoco_reference.py --bench    # MuJoCo's own step rate on the same models

The bench runs the zero-control collapse from qpos0 (contacts and limits on) for BENCH_STEPS
physics steps in one `mj_step(m, d, nstep=BENCH_STEPS)` call (the loop runs in C), best of
BENCH_REPEATS; `cargo test --release -p llpm-sim --test physics_perf -- --ignored --nocapture`
runs the same scenario in Rust.

Models: sim/src/physics/models/{hopper,walker2d_v5}.xml (Gymnasium's files, unmodified).
Every fixture is CSV with a header; floats are written with repr() so float64 round-trips.

Scenarios (frame_skip 4: one control step = 4 mj_step calls of 0.002 s, ctrl held):
  <model>_free.csv      contacts and joint limits disabled (mjDSBL_CONTACT | mjDSBL_LIMIT),
                        default state qpos0 at rest, controls U(-1, 1) from
                        numpy.random.default_rng(SEED), 100 control steps.
  <model>_limits.csv    as _free but joint limits on (contacts still off).
  <model>_collapse.csv  full model (contacts and limits on), zero control, 100 steps.
  <model>_random.csv    full model, random controls as _free, 100 steps.
  hopper_selfcontact.csv  the random rollout's control steps 390..440 (its state at 390
                        as the first row), where the torso and foot capsules touch (404).
  <model>_smooth.csv    5 random states: qpos, qvel, ctrl, then MuJoCo's mass matrix
                        (row-major, armature included), qfrc_bias and unconstrained qacc.
  falls.csv             for collapse and random: the first control step after which the
                        torso height qpos[1] is below the healthy height (Hopper 0.7,
                        Walker 0.8), run up to 2000 control steps (controls beyond 100 steps
                        continue the same generator).
Row k of a trace holds the state (qpos, qvel) at control step k and the ctrl applied
from step k to k+1 (zeros on the last row).
"""
import os
import sys

import mujoco
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
MODELS = os.path.join(ROOT, "sim", "src", "physics", "models")
OUT = os.path.join(ROOT, "sim", "tests", "fixtures", "mujoco")
FRAME_SKIP = 4
STEPS = 100
FALL_STEPS = 2000
SEED = 12345
BENCH_STEPS = 20000
BENCH_REPEATS = 5
HEALTHY_Z = {"hopper": 0.7, "walker2d": 0.8}
FILES = {"hopper": "hopper.xml", "walker2d": "walker2d_v5.xml"}


def load(name, disable=0):
    m = mujoco.MjModel.from_xml_path(os.path.join(MODELS, FILES[name]))
    m.opt.disableflags |= disable
    return m, mujoco.MjData(m)


def controls(nu, n):
    return np.random.default_rng(SEED).uniform(-1.0, 1.0, size=(n, nu))


def fmt(x):
    return repr(float(x))


def trace(name, disable, ctrl, path, start=0, steps=STEPS):
    m, d = load(name, disable)
    for k in range(start):
        d.ctrl[:] = ctrl[k]
        mujoco.mj_step(m, d, nstep=FRAME_SKIP)
    ctrl = ctrl[start:]
    mujoco.mj_forward(m, d)
    header = ["k"] + [f"ctrl{i}" for i in range(m.nu)] + [f"qpos{i}" for i in range(m.nq)] + [
        f"qvel{i}" for i in range(m.nv)]
    rows = []
    for k in range(steps + 1):
        u = ctrl[k] if k < steps else np.zeros(m.nu)
        rows.append([str(k)] + [fmt(x) for x in u] + [fmt(x) for x in d.qpos] + [fmt(x) for x in d.qvel])
        if k < steps:
            d.ctrl[:] = u
            mujoco.mj_step(m, d, nstep=FRAME_SKIP)
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(r) + "\n")


def fall_step(name, ctrl):
    m, d = load(name)
    for k in range(FALL_STEPS):
        d.ctrl[:] = ctrl[k]
        mujoco.mj_step(m, d, nstep=FRAME_SKIP)
        if d.qpos[1] < HEALTHY_Z[name]:
            return k + 1
    return -1


def smooth(name, path):
    m, d = load(name, mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT)
    rng = np.random.default_rng(SEED + 1)
    nv = m.nv
    header = ([f"qpos{i}" for i in range(m.nq)] + [f"qvel{i}" for i in range(nv)] +
              [f"ctrl{i}" for i in range(m.nu)] + [f"m{i}_{j}" for i in range(nv) for j in range(nv)] +
              [f"bias{i}" for i in range(nv)] + [f"qacc{i}" for i in range(nv)])
    rows = []
    for _ in range(5):
        mujoco.mj_resetData(m, d)
        d.qpos[:] = m.qpos0 + rng.uniform(-1.0, 1.0, size=m.nq)
        d.qvel[:] = rng.uniform(-3.0, 3.0, size=nv)
        d.ctrl[:] = rng.uniform(-1.0, 1.0, size=m.nu)
        mujoco.mj_forward(m, d)
        full = np.zeros((nv, nv))
        mujoco.mj_fullM(m, d, full)
        rows.append([fmt(x) for x in np.concatenate([d.qpos, d.qvel, d.ctrl, full.ravel(), d.qfrc_bias, d.qacc])])
    with open(path, "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows:
            f.write(",".join(r) + "\n")


def bench():
    import time
    for name in FILES:
        m, d = load(name)
        best = float("inf")
        for _ in range(BENCH_REPEATS):
            mujoco.mj_resetData(m, d)
            t0 = time.perf_counter()
            mujoco.mj_step(m, d, nstep=BENCH_STEPS)
            best = min(best, time.perf_counter() - t0)
        print(f"{name}: MuJoCo {mujoco.__version__} {BENCH_STEPS / best:.0f} physics steps/s "
              f"(zero-control collapse, {BENCH_STEPS} steps, best of {BENCH_REPEATS})")


def main():
    if "--bench" in sys.argv[1:]:
        bench()
        return
    os.makedirs(OUT, exist_ok=True)
    off = mujoco.mjtDisableBit.mjDSBL_CONTACT | mujoco.mjtDisableBit.mjDSBL_LIMIT
    falls = ["model,scenario,fall_step,fall_time_s"]
    for name in FILES:
        m, _ = load(name)
        rand = controls(m.nu, FALL_STEPS)
        zero = np.zeros((FALL_STEPS, m.nu))
        trace(name, off, rand, os.path.join(OUT, f"{name}_free.csv"))
        trace(name, mujoco.mjtDisableBit.mjDSBL_CONTACT, rand, os.path.join(OUT, f"{name}_limits.csv"))
        trace(name, 0, zero, os.path.join(OUT, f"{name}_collapse.csv"))
        trace(name, 0, rand, os.path.join(OUT, f"{name}_random.csv"))
        smooth(name, os.path.join(OUT, f"{name}_smooth.csv"))
        if name == "hopper":
            # Torso-foot capsule-capsule contact first occurs at control step 404.
            trace(name, 0, rand, os.path.join(OUT, f"{name}_selfcontact.csv"), start=390, steps=50)
        dt = m.opt.timestep * FRAME_SKIP
        for scen, u in (("collapse", zero), ("random", rand)):
            k = fall_step(name, u)
            falls.append(f"{name},{scen},{k},{fmt(k * dt) if k >= 0 else 'inf'}")
    with open(os.path.join(OUT, "falls.csv"), "w") as f:
        f.write("\n".join(falls) + "\n")
    print(f"mujoco {mujoco.__version__}: wrote fixtures to {OUT}", file=sys.stderr)


if __name__ == "__main__":
    main()
