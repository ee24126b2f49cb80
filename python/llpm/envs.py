"""Gymnasium envs over llpm's Rust simulators: :class:`LlpmEnv` and their registration."""

from __future__ import annotations

import os
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from llpm._llpm import RustEnv

#: Gymnasium id → llpm env name (as on llpm's command line).
ENV_IDS: dict[str, str] = {
    "llpm/Acrobot-v0": "acrobot",
    "llpm/Car-v0": "car",
    "llpm/Quadrotor-v0": "quadrotor",
    "llpm/HopperStanding-v0": "hopper-standing",
    "llpm/WalkerStanding-v0": "walker-standing",
}


def spaces_of(spec: dict[str, Any]) -> tuple[spaces.Box, spaces.Space]:
    """The observation and action spaces of an llpm env spec (see ``RustEnv.spec``)."""
    d = len(spec["obs_names"])
    obs_space = spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float32)
    if spec["discrete_n"] is not None:
        return obs_space, spaces.Discrete(spec["discrete_n"])
    low = np.asarray(spec["action_low"], dtype=np.float32)
    high = np.asarray(spec["action_high"], dtype=np.float32)
    return obs_space, spaces.Box(low, high, dtype=np.float32)


class LlpmEnv(gym.Env):
    """One llpm env (Rust) with Gymnasium's API.

    ``name`` is the llpm env name (``acrobot``, ``car``, ``quadrotor``, ``hopper-standing``,
    ``walker-standing``); its parameters are the ``[env]`` table of the config llpm ships
    (``configs/NAME.toml``) or of the TOML file ``config``.

    ``terminated`` and ``truncated`` are the Rust env's: termination is a success for
    Acrobot (the goal) and a failure for the others (``self.termination``); truncation is
    the env's own time limit (or the car's end of path), so no ``TimeLimit`` is needed.
    ``reset(seed=s)`` reseeds the env's ChaCha8 RNG with ``s`` exactly as llpm's
    ``Env::reset(Some(s))``; ``reset()`` continues its stream (a fresh env starts from seed 0),
    so runs are reproducible. ``info`` is empty; the reward is the task reward.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(
        self,
        name: str,
        config: str | os.PathLike[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode {render_mode!r}: expected None or 'rgb_array'")
        self._rust = RustEnv(
            name, None if config is None else os.fspath(config), render=render_mode == "rgb_array"
        )
        self.llpm_spec: dict[str, Any] = self._rust.spec
        self.llpm_name: str = self.llpm_spec["name"]
        self.observation_space, self.action_space = spaces_of(self.llpm_spec)
        self._discrete = self.llpm_spec["discrete_n"] is not None
        self._action_dim: int = self.llpm_spec["action_dim"]
        self.dt_s: float = self.llpm_spec["dt_s"]
        self.goal_obs = np.asarray(self.llpm_spec["goal_obs"], dtype=np.float32)
        self.termination: str = self.llpm_spec["termination"]
        self.metadata = {
            "render_modes": ["rgb_array"],
            "render_fps": max(1, round(1.0 / self.dt_s)),
        }
        self.render_mode = render_mode

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        obs = self._rust.reset(seed)
        return obs, {}

    def step(
        self, action: Any
    ) -> tuple[np.ndarray, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated = self._rust.step(self._as_wire(action))
        return obs, float(reward), terminated, truncated, {}

    def _as_wire(self, action: Any) -> np.ndarray:
        """The action as llpm's float32 wire row (a discrete action is its index)."""
        a = np.asarray(action, dtype=np.float32).reshape(-1)
        if a.shape[0] != self._action_dim:
            raise ValueError(
                f"action of shape {np.shape(action)}, expected {self.action_space.shape or '()'}"
            )
        return np.ascontiguousarray(a)

    def state(self) -> np.ndarray:
        """The full simulator state (float64, named by ``llpm_spec['state_names']``)."""
        return self._rust.state()

    def set_state(self, state: np.ndarray) -> None:
        """Restores a state from :meth:`state`."""
        self._rust.set_state(np.ascontiguousarray(state, dtype=np.float64))

    def expert_action(self) -> np.ndarray | int:
        """The built-in expert's action for the current state (an ``int`` if discrete)."""
        a = self._rust.expert_action()
        return int(a[0]) if self._discrete else a

    def render(self) -> np.ndarray | None:
        """The current state as an RGB picture, ``[400, 400, 3]`` uint8 (``render_mode='rgb_array'``).

        Drawn in Rust by ``llpm_sim::render``, the drawing ``llpm eval --video`` writes: the
        car from above on its path with the trace it drove since the reset, Acrobot's links,
        the quadrotor in an oblique view at its position and attitude, Hopper and Walker as
        their capsules at the bodies' poses.
        """
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode: pass render_mode='rgb_array'")
            return None
        return self._rust.render()


def register_envs() -> None:
    """Registers the five llpm envs with Gymnasium (idempotent); ``import llpm`` calls it."""
    for env_id, name in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="llpm.envs:LlpmEnv",
            vector_entry_point="llpm.vector:LlpmVectorEnv",
            kwargs={"name": name},
            disable_env_checker=False,
        )
