"""Stable-Baselines3 PPO on ``llpm/Car-v0`` through ``llpm.ProxyReward``: the LSO-LLPM
pipeline with llpm's proxy and an outside PPO. Prints the normalized score
``(R - random_return) / (expert_return - random_return)`` of the task return, with the
references of ``configs/car.toml``.

    llpm expert --env car -k 10 --out /tmp/car-expert
    llpm fit --env car --expert /tmp/car-expert --out /tmp/car-proxy.safetensors
    python tools/sb3_car_proxy.py --proxy /tmp/car-proxy.safetensors --steps 200000 --seed 0

Needs ``pip install ./python torch stable-baselines3`` (not part of the tests).
"""

from __future__ import annotations

import argparse
import time
import tomllib

import gymnasium as gym
import numpy as np

import llpm


def evaluate(model, episodes: int, seed: int) -> tuple[float, float]:
    """Mean task return and mean length of the deterministic policy over ``episodes``
    seeded episodes (episode ``k`` reset with ``derive_seed(seed, 11, k)``, 11 being llpm's
    EVAL_STREAM)."""
    env = gym.make("llpm/Car-v0")
    returns, lengths = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=llpm.derive_seed(seed, 11, k))
        total, done, steps = 0.0, False, 0
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, term, trunc, _ = env.step(action)
            total += float(r)
            steps += 1
            done = term or trunc
        returns.append(total)
        lengths.append(steps)
    return float(np.mean(returns)), float(np.mean(lengths))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--proxy", required=True, help="proxy.safetensors of `llpm fit --env car`")
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--episodes", type=int, default=20)
    args = parser.parse_args()

    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    gamma = 0.99
    venv = make_vec_env(
        lambda: llpm.ProxyReward(gym.make("llpm/Car-v0"), args.proxy, terminal_gamma=gamma),
        n_envs=args.envs,
        seed=args.seed,
    )
    model = PPO("MlpPolicy", venv, gamma=gamma, seed=args.seed, verbose=0, device="cpu")
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    wall = time.perf_counter() - start
    scores = tomllib.loads(llpm.shipped_config("car"))["scores"]
    ret, length = evaluate(model, args.episodes, args.seed)
    score = (ret - scores["random_return"]) / (scores["expert_return"] - scores["random_return"])
    print(f"SB3 PPO on llpm/Car-v0 with ProxyReward({args.proxy}), {args.steps} steps, seed {args.seed}: "
          f"{wall:.0f} s; task return {ret:.2f} over {args.episodes} episodes (mean length {length:.1f} steps); "
          f"normalized score {score:.3f}")


if __name__ == "__main__":
    main()
