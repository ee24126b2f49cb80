#!/usr/bin/env python3
"""A whole stable-baselines3 PPO training on Gymnasium's MuJoCo Hopper-v5, timed, to set
beside a whole `llpm train --env hopper-standing`. Run by hand:

    pip install stable-baselines3 torch "gymnasium[mujoco]"   # CPU torch is enough
    python3 tools/sb3_hopper_train.py [--steps 100000] [--threads 1] [--envs 1]

SB3's defaults for PPO (MlpPolicy 64x64 tanh, n_steps 2048 per env, batch 64, 10 epochs),
on `--envs` Hopper-v5 envs in a DummyVecEnv, seeded; prints env steps per wall second of
`model.learn` (collection, GAE and the updates, as llpm's train_seconds counts them).
"""

import argparse
import time

import gymnasium as gym
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.env_util import make_vec_env


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100_000)
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--envs", type=int, default=1)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    env = make_vec_env("Hopper-v5", n_envs=a.envs, seed=a.seed)
    model = PPO("MlpPolicy", env, seed=a.seed, device="cpu", verbose=0)
    start = time.perf_counter()
    model.learn(total_timesteps=a.steps)
    seconds = time.perf_counter() - start
    steps = model.num_timesteps
    print(
        f"SB3 {__import__('stable_baselines3').__version__} PPO on Hopper-v5 (MuJoCo "
        f"{__import__('mujoco').__version__}), {a.envs} env(s), {a.threads} torch thread(s): "
        f"{steps} env steps in {seconds:.1f} s = {steps / seconds:.0f} env steps/s"
    )


if __name__ == "__main__":
    main()
