#!/usr/bin/env python3
"""stable-baselines3 PPO update throughput, to set beside `llpm bench ppo`. Run by hand:

    pip install stable-baselines3 torch   # CPU torch is enough
    python3 tools/sb3_ppo_bench.py [--updates 3] [--threads 1] [--env car ...]

For each env's observation and action sizes (acrobot discrete 6->3, car 4->2, quadrotor 12->4,
hopper-standing 11->3, walker-standing 17->6) it builds SB3 PPO with the shapes `llpm bench
ppo` measures: MlpPolicy with net_arch 64x64 (separate policy and value nets, tanh, SB3's
default), n_steps 2048 on one env, batch_size 64, n_epochs 10; fills the rollout buffer once
with random observations (the update's cost does not depend on their values), then times
`model.train()` (epochs x minibatches: forward, losses, backward, clip, Adam) `--updates`
times after one warm-up and prints the median as samples x epochs / seconds.

`model.train()` excludes GAE (`compute_returns_and_advantage`, done at the end of the
rollout); llpm's `Ppo::update` includes it and the value pass over the batch, so this
comparison slightly favours SB3. torch's intra-op threads are set by `--threads` (default:
torch's own default); compare `--threads 1` with llpm's 1-thread column.
"""

import argparse
import statistics
import time

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO

# name: (obs_dim, action: ("discrete", n) or ("box", n))
SHAPES = {
    "acrobot": (6, ("discrete", 3)),
    "car": (4, ("box", 2)),
    "quadrotor": (12, ("box", 4)),
    "hopper-standing": (11, ("box", 3)),
    "walker-standing": (17, ("box", 6)),
}


class ShapeEnv(gym.Env):
    """An env with the right spaces and random observations; only its shapes matter here."""

    def __init__(self, obs_dim, action):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        kind, n = action
        if kind == "discrete":
            self.action_space = gym.spaces.Discrete(n)
        else:
            self.action_space = gym.spaces.Box(-1.0, 1.0, (n,), np.float32)
        self.rng = np.random.default_rng(0)
        self.t = 0

    def _obs(self):
        return self.rng.standard_normal(self.observation_space.shape).astype(np.float32)

    def reset(self, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        self.t += 1
        return self._obs(), float(self.rng.standard_normal()), False, self.t >= 500, {}


def bench(name, updates, n_steps, batch, epochs):
    obs_dim, action = SHAPES[name]
    model = PPO(
        "MlpPolicy",
        ShapeEnv(obs_dim, action),
        n_steps=n_steps,
        batch_size=batch,
        n_epochs=epochs,
        policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64])),
        device="cpu",
        seed=0,
        verbose=0,
    )
    # Fill the rollout buffer once (as model.learn would), then train on it repeatedly.
    model.learn(total_timesteps=n_steps)
    model.train()  # warm-up
    secs = []
    for _ in range(updates):
        start = time.perf_counter()
        model.train()
        secs.append(time.perf_counter() - start)
    return n_steps * epochs / statistics.median(secs)


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", action="append", choices=list(SHAPES), help="repeatable; default all")
    p.add_argument("--updates", type=int, default=3)
    p.add_argument("--samples", type=int, default=2048)
    p.add_argument("--minibatch", type=int, default=64)
    p.add_argument("--epochs", type=int, default=10)
    p.add_argument("--threads", type=int, help="torch.set_num_threads (default: torch's)")
    args = p.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(
        f"SB3 PPO update (torch {torch.__version__}, {torch.get_num_threads()} threads): "
        f"64x64 MlpPolicy, {args.samples} samples x {args.epochs} epochs, minibatch "
        f"{args.minibatch}, median of {args.updates} updates"
    )
    print(f"{'env':<16} {'obs':>4} {'act':>10} {'samples/s':>14}")
    for name in args.env or list(SHAPES):
        obs_dim, (kind, n) = SHAPES[name]
        rate = bench(name, args.updates, args.samples, args.minibatch, args.epochs)
        act = f"{n} (disc)" if kind == "discrete" else str(n)
        print(f"{name:<16} {obs_dim:>4} {act:>10} {rate:>14.0f}")


if __name__ == "__main__":
    main()
