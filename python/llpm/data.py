"""Expert datasets: :func:`load_expert` / :func:`save_expert` in llpm's format (read and
written by the Rust code llpm itself uses), and converters from ``imitation``'s saved
trajectories and Minari datasets (observations only).

llpm's format (``src/expert.rs``): ``DIR/observations.npz`` holding ``observations``
(float32 ``[N, obs_dim]``, trajectories back to back, each its reset state then one state per
step) and ``traj_lengths`` (int64 ``[K]``, states per trajectory), or ``observations.csv``
with a ``traj`` column, or (the car) a directory of MCAP logs of ``llpm car``.
"""

from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from llpm import _llpm

PathLike = str | os.PathLike[str]


def load_expert(path: PathLike) -> list[np.ndarray]:
    """The trajectories of an expert dataset as llpm reads it: a directory holding
    ``observations.npz`` / ``.csv`` (or such a file), or car logs (a ``.mcap`` file or a
    directory of them, whose drives become trajectories). One float32 ``[T_k, obs_dim]``
    array per trajectory. ``OSError`` / ``ValueError`` name the file at fault."""
    p = os.fspath(path)
    logs = _car_logs_at(p)
    if logs:
        return [traj for log in logs for traj in _llpm.read_car_log(log)]
    obs, lengths = _llpm.read_expert(p)
    return np.split(obs, np.cumsum(lengths)[:-1])


def save_expert(
    out: PathLike,
    trajectories: Iterable[np.ndarray],
    obs_names: Sequence[str] = (),
    fmt: str = "npz",
) -> str:
    """Writes trajectories (each ``[T_k, obs_dim]``) as ``OUT/observations.npz`` (or
    ``.csv`` with ``fmt='csv'``, columns named ``obs_names``), the dataset ``llpm fit
    --expert OUT`` reads; returns the file written. ``ValueError`` for trajectories of
    different widths, non-finite values, or no transition at all."""
    trajs = [np.asarray(t, dtype=np.float32) for t in trajectories]
    if not trajs:
        raise ValueError(f"{os.fspath(out)!r}: no trajectory to write")
    widths = {t.shape[1] if t.ndim == 2 else -1 for t in trajs}
    if len(widths) != 1 or -1 in widths:
        raise ValueError(f"{os.fspath(out)!r}: trajectories must be [T, obs_dim] of one width, got shapes {[t.shape for t in trajs]}")
    if fmt not in ("npz", "csv"):
        raise ValueError(f"fmt {fmt!r}: expected 'npz' or 'csv'")
    os.makedirs(out, exist_ok=True)
    file = os.path.join(os.fspath(out), f"observations.{fmt}")
    obs = np.ascontiguousarray(np.concatenate(trajs, axis=0))
    _llpm.write_expert(file, obs, [len(t) for t in trajs], list(obs_names))
    return file


def _car_logs_at(path: str) -> list[str]:
    """The car logs ``path`` names (as ``llpm fit --expert`` decides): itself if ``.mcap``, a
    directory's ``.mcap`` files when it holds no observations file."""
    if not os.path.isdir(path):
        return [path] if path.lower().endswith(".mcap") else []
    if any(os.path.exists(os.path.join(path, f)) for f in ("observations.npz", "observations.csv")):
        return []
    return sorted(f for f in glob.glob(os.path.join(path, "*")) if f.lower().endswith(".mcap") and os.path.isfile(f))


# --- imitation --------------------------------------------------------------------------


def _imitation_trajectories(source: Any) -> list[np.ndarray]:
    """Observations per trajectory of ``imitation`` trajectories: a sequence of objects with
    ``.obs`` (``imitation.data.types.Trajectory``), a directory written by
    ``imitation.data.serialize.save`` (imitation >= 1.0: a HuggingFace ``datasets`` dataset;
    read with ``datasets`` or ``pyarrow``), or the ``.npz`` of imitation 0.3–0.4 (``obs``,
    ``acts``, ``indices``, ...; no pickle is loaded)."""
    if not isinstance(source, (str, os.PathLike)):
        return [np.asarray(t.obs, dtype=np.float32) for t in source]
    path = os.fspath(source)
    if os.path.isdir(path):
        return _imitation_hf_dir(path)
    try:
        data = np.load(path, allow_pickle=False)
    except (OSError, ValueError) as err:
        raise ValueError(f"{path!r}: not an imitation .npz of trajectories (pickled files are not read): {err}") from err
    with data:
        for key in ("obs", "acts", "indices"):
            if key not in data.files:
                raise ValueError(f"{path!r}: no `{key}` array, expected imitation's npz (obs, acts, infos, terminal, indices)")
        obs, acts, indices = data["obs"], data["acts"], data["indices"].astype(np.int64)
    if len(obs) != len(acts) + len(indices) + 1:
        raise ValueError(
            f"{path!r}: {len(obs)} observations for {len(acts)} actions in {len(indices) + 1} trajectories, "
            f"expected actions + trajectories"
        )
    return [np.asarray(o, dtype=np.float32) for o in np.split(obs, indices + np.arange(1, len(indices) + 1))]


def _imitation_hf_dir(path: str) -> list[np.ndarray]:
    try:
        import datasets  # type: ignore[import-not-found]

        table = datasets.load_from_disk(path)
        return [np.asarray(row["obs"], dtype=np.float32) for row in table]
    except ImportError:
        pass
    try:
        import pyarrow as pa  # type: ignore[import-not-found]
    except ImportError as err:
        raise ValueError(f"{path!r}: a `datasets` directory of imitation >= 1.0; reading it needs `datasets` or `pyarrow`") from err
    files = sorted(glob.glob(os.path.join(path, "data-*.arrow")))
    if not files:
        raise ValueError(f"{path!r}: no data-*.arrow file (is this a directory of imitation.data.serialize.save?)")
    out: list[np.ndarray] = []
    for f in files:
        with pa.memory_map(f) as source:
            table = pa.ipc.open_stream(source).read_all()
        out.extend(np.asarray(o, dtype=np.float32) for o in table.column("obs").to_pylist())
    return out


def from_imitation(source: Any, out: PathLike, obs_names: Sequence[str] = ()) -> str:
    """Converts ``imitation`` trajectories (see :func:`_imitation_trajectories` for the
    sources read) to llpm's ``OUT/observations.npz``; returns the file written. Only the
    observations are kept (llpm learns from states)."""
    return save_expert(out, _imitation_trajectories(source), obs_names)


# --- Minari -----------------------------------------------------------------------------


def _minari_trajectories(source: Any) -> list[np.ndarray]:
    """Observations per episode of a Minari dataset: a ``MinariDataset`` (anything with
    ``iterate_episodes()``), a dataset directory (``DIR/data/main_data.hdf5``, Minari's HDF5
    layout of 0.4–0.5: a group ``episode_ID`` per episode with an ``observations`` dataset of
    ``T + 1`` rows; read with ``h5py``), or a dataset id given to ``minari.load_dataset``."""
    if hasattr(source, "iterate_episodes"):
        return [_box_obs(ep.observations, f"episode {ep.id}") for ep in source.iterate_episodes()]
    path = os.fspath(source)
    hdf5 = os.path.join(path, "data", "main_data.hdf5")
    if os.path.isdir(path):
        if not os.path.exists(hdf5):
            raise ValueError(f"{path!r}: no data/main_data.hdf5 (only Minari's HDF5 data format is read without minari)")
        try:
            import h5py  # type: ignore[import-not-found]
        except ImportError as err:
            raise ValueError(f"{hdf5!r}: reading Minari's HDF5 needs h5py") from err
        with h5py.File(hdf5, "r") as f:
            names = sorted((k for k in f.keys() if k.startswith("episode_")), key=lambda k: int(k.split("_", 1)[1]))
            if not names:
                raise ValueError(f"{hdf5!r}: no episode_ID group")
            return [_box_obs(f[k]["observations"], f"{hdf5}: {k}") for k in names]
    try:
        import minari  # type: ignore[import-not-found]
    except ImportError as err:
        raise ValueError(f"{path!r}: not a directory; loading a dataset id needs minari") from err
    return _minari_trajectories(minari.load_dataset(path))


def _box_obs(obs: Any, where: str) -> np.ndarray:
    if isinstance(obs, dict) or hasattr(obs, "keys"):
        raise ValueError(f"{where}: dict observations; llpm takes flat (Box) observations")
    a = np.asarray(obs, dtype=np.float32)
    if a.ndim != 2:
        raise ValueError(f"{where}: observations of shape {a.shape}, expected [T + 1, obs_dim]")
    return a


def from_minari(source: Any, out: PathLike, obs_names: Sequence[str] = ()) -> str:
    """Converts a Minari dataset (see :func:`_minari_trajectories`) to llpm's
    ``OUT/observations.npz``; returns the file written. Only observations are kept."""
    return save_expert(out, _minari_trajectories(source), obs_names)
