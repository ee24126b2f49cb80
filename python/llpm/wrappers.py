""":class:`ProxyReward`: the fitted proxy reward in place of the task reward."""

from __future__ import annotations

import os
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from llpm._llpm import RewardModel


class ProxyReward(gym.Wrapper):
    """Replaces the task reward by the reward of a reward model file (``llpm fit``'s
    ``proxy.safetensors``, or one of ``llpm train``): ``r(s, s')`` computed in Rust exactly as
    llpm's actors compute it. The task reward goes to ``info['task_reward']``.

    llpm's PPO values a terminal state ``s_T`` as ``r_term / (1 − γ)``: by default
    (``terminal="absorb"``, llpm's ``[train] terminal``) ``r_term = r(s_T, s_T)``, the model's
    own reward of staying there; with ``terminal="meaning"`` the model's greatest reward at a
    goal, its least at a failure (``RewardModel.terminal_value``). Libraries that stop the
    return at termination (Stable-Baselines3, ...) miss that value; with ``terminal_gamma=γ``
    the terminal step's reward gets ``γ · terminal_value`` added, which gives them the same
    return (``info['terminal_value']`` holds it on those steps).

    Raises ``OSError`` / ``ValueError`` (naming the file) for a file that cannot be used,
    and ``ValueError`` if the model was fitted on another env or observation width.
    """

    def __init__(
        self,
        env: gym.Env,
        path: str | os.PathLike[str],
        terminal_gamma: float | None = None,
        terminal: str = "absorb",
    ) -> None:
        super().__init__(env)
        self.model = RewardModel(os.fspath(path))
        shape = env.observation_space.shape
        if shape is None or shape != (self.model.obs_dim,):
            raise ValueError(
                f"{os.fspath(path)!r}: the model takes {self.model.obs_dim} observations, "
                f"the env's observation space is {env.observation_space}"
            )
        name = getattr(env.unwrapped, "llpm_name", None)
        if self.model.env is not None and name is not None and self.model.env != name:
            raise ValueError(
                f"{os.fspath(path)!r}: fitted on env {self.model.env!r} (llpm.env), "
                f"this env is {name!r}"
            )
        if terminal not in ("absorb", "meaning"):
            raise ValueError(f"terminal = {terminal!r}, expected 'absorb' or 'meaning'")
        self._absorb = terminal == "absorb"
        success = getattr(env.unwrapped, "termination", "failure") == "success"
        self._terminal_value = float("nan")
        if terminal_gamma is not None:
            if not 0.0 <= terminal_gamma < 1.0:
                raise ValueError(f"terminal_gamma = {terminal_gamma}, expected 0 <= γ < 1")
            self._terminal_value = self.model.terminal_value(success, terminal_gamma)
        self._gamma = terminal_gamma
        self._last: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._last = np.asarray(obs, dtype=np.float32)
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        if self._last is None:
            raise RuntimeError("ProxyReward.step before reset")
        obs, task_reward, terminated, truncated, info = self.env.step(action)
        nxt = np.asarray(obs, dtype=np.float32)
        reward = float(self.model.rewards(self._last[None, :], nxt[None, :])[0])
        info = dict(info)
        info["task_reward"] = float(task_reward)
        if terminated and self._gamma is not None:
            value = self._terminal_value
            if self._absorb:
                here = nxt[None, :]
                value = float(self.model.rewards(here, here)[0]) / (1.0 - self._gamma)
            reward += self._gamma * value
            info["terminal_value"] = value
        self._last = nxt
        return obs, reward, terminated, truncated, info
