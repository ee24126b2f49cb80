"""llpm for Python: llpm's simulators as Gymnasium envs, its vectorised env, proxy rewards,
policies and expert datasets, computed in Rust (the extension module ``llpm._llpm``).

``import llpm`` registers ``llpm/Acrobot-v0``, ``llpm/Car-v0``, ``llpm/Quadrotor-v0``,
``llpm/HopperStanding-v0`` and ``llpm/WalkerStanding-v0`` with Gymnasium.
"""

from llpm._llpm import derive_seed, env_names, shipped_config
from llpm.data import from_imitation, from_minari, load_expert, save_expert
from llpm.envs import ENV_IDS, LlpmEnv, register_envs
from llpm.policy import LoadedPolicy, load_policy
from llpm.vector import LlpmVectorEnv
from llpm.wrappers import ProxyReward

register_envs()


def export_onnx(policy_path: str, out_path: str, opset: int = 17) -> None:
    """Writes the policy at ``policy_path`` as an ONNX graph (normaliser folded in) to
    ``out_path``; needs the ``onnx`` package. See :mod:`llpm.onnx_export`."""
    from llpm.onnx_export import export_onnx as _export

    _export(policy_path, out_path, opset=opset)


__all__ = [
    "ENV_IDS",
    "LlpmEnv",
    "LlpmVectorEnv",
    "LoadedPolicy",
    "ProxyReward",
    "derive_seed",
    "env_names",
    "export_onnx",
    "from_imitation",
    "from_minari",
    "load_expert",
    "load_policy",
    "register_envs",
    "save_expert",
    "shipped_config",
]
