""":func:`export_onnx`: an llpm policy as an ONNX graph, normaliser folded in.

The graph takes ``obs`` (float32 ``[B, obs_dim]``) and gives ``action``: the Gaussian mean
``[B, act_dim]`` of a continuous policy, or the arg-max index (int64 ``[B]``) of a discrete one,
plus ``logits`` ``[B, n]`` for a discrete policy. Built with ``onnx.helper``.
"""

from __future__ import annotations

import os

import numpy as np

from llpm.policy import load_policy


def export_onnx(policy_path: str | os.PathLike[str], out_path: str | os.PathLike[str], opset: int = 17) -> None:
    """Writes the policy at ``policy_path`` as ONNX to ``out_path``."""
    import onnx
    from onnx import TensorProto, helper, numpy_helper

    policy = load_policy(policy_path)
    mean, inv_std, clip = policy.normalizer()
    d = policy.obs_dim
    inits = [
        numpy_helper.from_array(np.asarray(mean, np.float32), "obs_mean"),
        numpy_helper.from_array(np.asarray(inv_std, np.float32), "obs_inv_std"),
        numpy_helper.from_array(np.array(-clip, np.float32), "clip_lo"),
        numpy_helper.from_array(np.array(clip, np.float32), "clip_hi"),
    ]
    nodes = [
        helper.make_node("Sub", ["obs", "obs_mean"], ["centered"]),
        helper.make_node("Mul", ["centered", "obs_inv_std"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "clip_lo", "clip_hi"], ["x0"]),
    ]
    x = "x0"
    activations = {"tanh": "Tanh", "relu": "Relu"}
    for i, (w, b, act) in enumerate(policy.layers()):
        # Gemm with transB computes x · Wᵀ + b: the PyTorch Linear layout llpm stores.
        inits += [
            numpy_helper.from_array(np.asarray(w, np.float32), f"l{i}.weight"),
            numpy_helper.from_array(np.asarray(b, np.float32), f"l{i}.bias"),
        ]
        z = f"z{i}"
        nodes.append(helper.make_node("Gemm", [x, f"l{i}.weight", f"l{i}.bias"], [z], transB=1))
        if act in activations:
            x = f"h{i}"
            nodes.append(helper.make_node(activations[act], [z], [x]))
        elif act == "identity":
            x = z
        else:
            raise ValueError(f"{os.fspath(policy_path)!r}: layer {i} activation {act!r} has no ONNX op here")
    outputs = []
    if policy.discrete_n is None:
        nodes.append(helper.make_node("Identity", [x], ["action"]))
        outputs.append(helper.make_tensor_value_info("action", TensorProto.FLOAT, ["batch", policy.action_dim]))
    else:
        nodes.append(helper.make_node("Identity", [x], ["logits"]))
        nodes.append(helper.make_node("ArgMax", ["logits"], ["action"], axis=1, keepdims=0, select_last_index=0))
        outputs.append(helper.make_tensor_value_info("action", TensorProto.INT64, ["batch"]))
        outputs.append(helper.make_tensor_value_info("logits", TensorProto.FLOAT, ["batch", policy.discrete_n]))
    graph = helper.make_graph(
        nodes,
        "llpm_policy",
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["batch", d])],
        outputs,
        initializer=inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", opset)], producer_name="llpm")
    model.ir_version = min(model.ir_version, 9)
    for key, value in policy.metadata.items():
        entry = model.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(model)
    onnx.save(model, os.fspath(out_path))
