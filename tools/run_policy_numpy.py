#!/usr/bin/env python3
"""Run an llpm policy file with numpy alone (no safetensors or torch package).

    python3 tools/run_policy_numpy.py RUN/policy.safetensors OBS > actions.csv

OBS is an expert dataset written by `llpm expert` (observations.npz, or observations.csv
whose `traj` column is skipped) or any CSV with a header and one column per observation.
Prints a CSV with a header (`a0,a1,...` or `action`) and one row per observation: the
policy's deterministic action, as `llpm eval` takes it.

How a policy file runs (the format is documented in llpm_nn::Policy):
1. safetensors: 8-byte little-endian header length n, n bytes of JSON naming each tensor's
   dtype, shape and byte range in the data that follows, and `__metadata__` (strings).
2. Normalise the observation: clip((obs - obs_mean) / sqrt(obs_var + eps), -clip, clip),
   with eps = metadata `llpm.obs_eps`, clip = metadata `llpm.obs_clip`.
3. Layer l of the network is `{2l}.weight` ([out, in], as PyTorch's nn.Linear) and
   `{2l}.bias`: x = act_l(W x + b), with act_l from the metadata `mlp` JSON
   ("activations": "tanh", "relu" or "identity"; the last layer is identity).
4. Continuous (`llpm.action = continuous:N`): the action is the mean, clipped to [-1, 1].
   Discrete (`discrete:N`): the arg-max logit (the first on ties).
"""

import csv
import json
import struct
import sys

import numpy as np

DTYPES = {"F32": "<f4", "F64": "<f8", "I64": "<i8", "I32": "<i4"}


def read_safetensors(path):
    """Returns ({name: array}, {metadata key: string})."""
    with open(path, "rb") as f:
        data = f.read()
    (n,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    tensors = {}
    for name, info in header.items():
        start, end = info["data_offsets"]
        raw = data[base + start : base + end]
        arr = np.frombuffer(raw, dtype=DTYPES[info["dtype"]]).reshape(info["shape"])
        tensors[name] = arr
    return tensors, meta


ACTIVATIONS = {
    "tanh": np.tanh,
    "relu": lambda x: np.maximum(x, 0.0),
    "identity": lambda x: x,
}


def load_policy(path):
    """A function mapping observations [n, obs_dim] to deterministic actions."""
    tensors, meta = read_safetensors(path)
    if meta.get("llpm.kind") != "policy":
        raise SystemExit(f"{path}: not an llpm policy file (llpm.kind = {meta.get('llpm.kind')!r})")
    kind, n = meta["llpm.action"].split(":")
    mlp = json.loads(meta["mlp"])
    acts = [ACTIVATIONS[a] for a in mlp["activations"]]
    layers = [
        (
            tensors[f"{2 * l}.weight"].astype(np.float64),
            tensors[f"{2 * l}.bias"].astype(np.float64),
            act,
        )
        for l, act in enumerate(acts)
    ]
    mean = tensors["obs_mean"].astype(np.float64)
    var = tensors["obs_var"].astype(np.float64)
    eps = float(meta["llpm.obs_eps"])
    clip = float(meta["llpm.obs_clip"])

    def act(obs):
        x = np.clip((np.asarray(obs, np.float64) - mean) / np.sqrt(var + eps), -clip, clip)
        for w, b, f in layers:
            x = f(x @ w.T + b)
        if kind == "continuous":
            return np.clip(x, -1.0, 1.0)
        return np.argmax(x, axis=1)[:, None].astype(np.float64)

    return act, kind, int(n)


def read_observations(path):
    if path.endswith(".npz"):
        return np.load(path)["observations"].astype(np.float64)
    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    header, rows = rows[0], rows[1:]
    keep = [i for i, h in enumerate(header) if h != "traj"]
    return np.array([[float(r[i]) for i in keep] for r in rows], np.float64)


def main():
    if len(sys.argv) != 3:
        raise SystemExit(__doc__.split("\n\n")[1])
    act, kind, n = load_policy(sys.argv[1])
    actions = act(read_observations(sys.argv[2]))
    out = csv.writer(sys.stdout, lineterminator="\n")
    out.writerow([f"a{k}" for k in range(n)] if kind == "continuous" else ["action"])
    for row in actions:
        out.writerow([repr(float(v)) for v in row])


if __name__ == "__main__":
    main()
