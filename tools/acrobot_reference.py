#!/usr/bin/env python3
"""Writes sim/tests/fixtures/acrobot_trace.csv: a Gymnasium Acrobot-v1 reference trace.

Run by hand (needs `pip install gymnasium`):  python3 tools/acrobot_reference.py

Three traces of 200 steps each: `reset` starts from Gymnasium's own reset(seed=0) state
(float32-rounded, as Gymnasium stores it); `set` and `near_top` start from hand-set float64 states
(`near_top` starts above the goal height, so `terminated` is exercised).
Actions are a fixed pseudo-random sequence (a small LCG, so any language can regenerate it)
applied to the unwrapped env, which keeps stepping past termination. Every float is written
with repr(), i.e. the shortest string that round-trips the float64 exactly. The Rust test
`acrobot_matches_gymnasium_fixture` (sim/tests/acrobot_parity.rs) replays the same actions.
"""
import csv
import os

import gymnasium as gym
import numpy as np

STEPS = 200
OUT = os.path.join(os.path.dirname(__file__), "..", "sim", "tests", "fixtures", "acrobot_trace.csv")


def actions(seed, n):
    """A fixed action sequence in {0, 1, 2}: LCG x <- (1103515245 x + 12345) mod 2^31, a = (x >> 16) % 3."""
    x = seed
    out = []
    for _ in range(n):
        x = (1103515245 * x + 12345) % (2**31)
        out.append((x >> 16) % 3)
    return out


def trace(name, env, start_state, seed):
    rows = []
    env.state = np.asarray(start_state)
    s = env.state
    rows.append([name, 0, -1, *(repr(float(v)) for v in s), "0.0", 0])
    for t, a in enumerate(actions(seed, STEPS), start=1):
        obs, reward, terminated, truncated, _ = env.step(a)
        s = env.state
        rows.append([name, t, a, *(repr(float(v)) for v in s), repr(float(reward)), int(terminated)])
    return rows


def main():
    env = gym.make("Acrobot-v1").unwrapped
    env.reset(seed=0)
    reset_state = env.state.copy()  # float32, as Gymnasium draws it
    rows = trace("reset", env, reset_state, seed=1)
    rows += trace("set", env, np.array([0.3, -1.2, 2.5, -4.0], dtype=np.float64), seed=2)
    rows += trace("near_top", env, np.array([2.8, 0.3, 0.0, 0.0], dtype=np.float64), seed=3)
    os.makedirs(os.path.dirname(OUT), exist_ok=True)
    with open(OUT, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["trace", "step", "action", "theta1", "theta2", "dtheta1", "dtheta2", "reward", "terminated"])
        w.writerows(rows)
    print(f"wrote {len(rows)} rows to {os.path.normpath(OUT)} (gymnasium {gym.__version__}, numpy {np.__version__})")


if __name__ == "__main__":
    main()
