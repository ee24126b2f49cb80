"""Env steps per second from Python: llpm's vector env (``llpm.LlpmVectorEnv``, N envs
stepped in Rust in one call) against Gymnasium's MuJoCo ``Hopper-v5`` in ``SyncVectorEnv``
(one Python call per env step), in the same run, random actions drawn beforehand; the best
of ``--repeats`` interleaved rounds (a shared machine's load varies).

    python tools/py_vecenv_bench.py --envs 16 --steps 2000

Needs ``pip install ./python "gymnasium[mujoco]"`` (not part of the tests).
"""

from __future__ import annotations

import argparse
import time
from typing import Callable

import gymnasium as gym
import numpy as np

import llpm


def rate(make: Callable[[], gym.vector.VectorEnv], steps: int, seed: int) -> float:
    """Env steps per second of ``steps`` vector steps with seeded random actions."""
    venv = make()
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    shape = venv.action_space.shape
    actions = rng.uniform(-1.0, 1.0, size=(steps, *shape)).astype(np.float32)
    start = time.perf_counter()
    for t in range(steps):
        venv.step(actions[t])
    wall = time.perf_counter() - start
    venv.close()
    return steps * venv.num_envs / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeats", type=int, default=3, help="rounds over all cases; the best of each is printed")
    args = parser.parse_args()
    n = args.envs
    cases: list[tuple[str, Callable[[], gym.vector.VectorEnv]]] = [
        ("llpm LlpmVectorEnv hopper-standing (Rust, 1 thread)", lambda: llpm.LlpmVectorEnv("hopper-standing", n, args.seed)),
        ("llpm LlpmVectorEnv hopper-standing (Rust, rayon)", lambda: llpm.LlpmVectorEnv("hopper-standing", n, args.seed, parallel=True)),
        ("llpm/HopperStanding-v0 in SyncVectorEnv", lambda: gym.vector.SyncVectorEnv([lambda: gym.make("llpm/HopperStanding-v0")] * n)),
        ("MuJoCo Hopper-v5 in SyncVectorEnv", lambda: gym.vector.SyncVectorEnv([lambda: gym.make("Hopper-v5")] * n)),
    ]
    results: dict[str, float] = {}
    for _ in range(args.repeats):  # rounds over the cases, so that a busy moment hits all
        for name, make in cases:
            results[name] = max(results.get(name, 0.0), rate(make, args.steps, args.seed))
    for name, _ in cases:
        print(f"{name:55s} {results[name]:12.0f} env steps/s  (N = {n}, {args.steps} vector steps, best of {args.repeats})")
    ours = results[cases[0][0]]
    theirs = results[cases[-1][0]]
    print(f"llpm vector env / MuJoCo SyncVectorEnv: {ours / theirs:.1f}x")


if __name__ == "__main__":
    main()
