""":class:`LlpmVectorEnv`: ``N`` llpm envs stepped in Rust in one call (no Python per env
step), with Gymnasium's ``VectorEnv`` API and same-step autoreset."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from llpm._llpm import RewardModel, RustVecEnv
from llpm.envs import spaces_of


class LlpmVectorEnv(VectorEnv):
    """``num_envs`` copies of the llpm env ``name`` (``acrobot``, ``car``, ...; parameters of
    its shipped config or of the TOML file ``config``), stepped together in Rust without the
    GIL (across cores with ``parallel=True``; results are identical either way).

    Seeding follows llpm: ``reset(seed=s)`` resets env ``i`` with
    ``derive_seed(s, ENV_STREAM, i)`` (as llpm's actors do), so env ``i`` matches an
    :class:`~llpm.envs.LlpmEnv` reset with that seed; ``reset()`` without a seed continues each
    env's stream (the first one uses ``seed`` of the constructor).

    Autoreset is Gymnasium's ``SAME_STEP`` mode: an env whose episode ends is reset within
    the step; ``obs`` holds its new first observation, ``infos['final_obs']`` (``[N, d]``,
    rows of running envs 0) its last one, flagged by ``infos['_final_obs']``. With
    ``proxy=PATH`` the rewards are those of that reward model (the transition to the final
    observation for envs that ended, as llpm's actors compute them) and
    ``infos['task_reward']`` holds the task rewards.
    """

    def __init__(
        self,
        name: str,
        num_envs: int = 1,
        seed: int = 0,
        config: str | os.PathLike[str] | None = None,
        parallel: bool = False,
        proxy: str | os.PathLike[str] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if render_mode is not None:
            raise ValueError("LlpmVectorEnv does not render; use LlpmEnv(render_mode='rgb_array')")
        self._rust = RustVecEnv(name, num_envs, seed, None if config is None else os.fspath(config), parallel)
        self.llpm_spec: dict[str, Any] = self._rust.spec
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = spaces_of(self.llpm_spec)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}
        self.render_mode = None
        self._action_dim: int = self.llpm_spec["action_dim"]
        self._proxy = None if proxy is None else RewardModel(os.fspath(proxy))
        if self._proxy is not None and self._proxy.obs_dim != self.single_observation_space.shape[0]:
            raise ValueError(f"{os.fspath(proxy)!r}: the model takes {self._proxy.obs_dim} observations, the env has {self.single_observation_space.shape[0]}")
        self._last: np.ndarray | None = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        if seed is not None:
            self._np_random_seed = seed
        obs = self._rust.reset(seed)
        self._last = obs
        return obs, {}

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        a = np.ascontiguousarray(np.asarray(actions, dtype=np.float32).reshape(self.num_envs, self._action_dim))
        obs, task_reward, terminated, truncated, final_obs = self._rust.step(a)
        done = terminated | truncated
        infos: dict[str, Any] = {}
        if done.any():
            infos["final_obs"] = final_obs
            infos["_final_obs"] = done
        reward = task_reward.astype(np.float64)
        if self._proxy is not None:
            assert self._last is not None
            nxt = np.where(done[:, None], final_obs, obs)
            reward = self._proxy.rewards(self._last, np.ascontiguousarray(nxt)).astype(np.float64)
            infos["task_reward"] = task_reward
        self._last = obs
        return obs, reward, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        """Nothing to close: the envs live in this process."""
