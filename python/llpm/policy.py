""":func:`load_policy`: an llpm policy file acting deterministically from Python."""

from __future__ import annotations

import os

import numpy as np

from llpm._llpm import Policy


class LoadedPolicy:
    """A policy safetensors of ``llpm train`` (``runs/NAME/policy.safetensors``).

    :meth:`act` gives the deterministic action (the Gaussian mean, unclipped as llpm's
    actors take it — the env clips to its box — or the arg-max index), computed in Rust
    with llpm's own normaliser and network. ``metadata`` is the file's metadata.
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.path = os.fspath(path)
        self._rust = Policy(self.path)
        self.metadata: dict[str, str] = self._rust.metadata
        self.env: str | None = self.metadata.get("llpm.env")
        self.obs_dim: int = self._rust.obs_dim
        self.action_dim: int = self._rust.action_dim
        self.discrete_n: int | None = self._rust.discrete_n

    def act(self, obs: np.ndarray) -> np.ndarray | int:
        """The action for one observation ``[obs_dim]`` (an ``int`` if discrete) or for a
        batch ``[B, obs_dim]`` (``[B, action_dim]``, or ``[B]`` int64 if discrete)."""
        x = np.ascontiguousarray(obs, dtype=np.float32)
        single = x.ndim == 1
        a = self._rust.act(x.reshape(1, -1) if single else x)
        if self.discrete_n is not None:
            idx = a[:, 0].astype(np.int64)
            return int(idx[0]) if single else idx
        return a[0] if single else a

    def __call__(self, obs: np.ndarray) -> np.ndarray | int:
        return self.act(obs)

    def layers(self) -> list[tuple[np.ndarray, np.ndarray, str]]:
        """``(weight [out, in], bias [out], activation)`` per layer."""
        return self._rust.layers()

    def normalizer(self) -> tuple[np.ndarray, np.ndarray, float]:
        """``(mean, inv_std, clip)``: ``x = clip((obs − mean) · inv_std, ±clip)`` in float32."""
        return self._rust.normalizer()

    def __repr__(self) -> str:
        return f"LoadedPolicy({self.path!r}, env={self.env!r}, action={self.metadata.get('llpm.action')!r})"


def load_policy(path: str | os.PathLike[str]) -> LoadedPolicy:
    """Loads a policy file; ``OSError`` if unreadable, ``ValueError`` naming the bad entry."""
    return LoadedPolicy(path)
