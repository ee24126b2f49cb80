#!/usr/bin/env python3
"""Gymnasium Acrobot-v1 step rate on this machine, to compare with llpm-sim's bench.

Run by hand right before/after `cargo bench -p llpm-sim --bench step -- single_env`
(needs `pip install gymnasium`):  python3 tools/acrobot_step_rate.py
"""
import timeit

import gymnasium as gym

N = 20000


def main():
    env = gym.make("Acrobot-v1")
    env.reset(seed=0)
    raw = env.unwrapped

    def step_unwrapped():
        raw.step(1)

    def step_wrapped():
        _, _, terminated, truncated, _ = env.step(1)
        if terminated or truncated:
            env.reset()

    for name, fn in [("unwrapped AcrobotEnv.step", step_unwrapped), ("gym.make(...).step", step_wrapped)]:
        t = min(timeit.repeat(fn, number=N, repeat=5)) / N
        print(f"gymnasium {gym.__version__} {name}: {t * 1e6:.2f} us/step = {1 / t:,.0f} steps/s")


if __name__ == "__main__":
    main()
