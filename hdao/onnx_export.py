"""``auvctl export METHOD --onnx FILE``: a trained policy as an ONNX graph.

The graph holds the observation normalisation and the networks, written node by node
from the verified policy file (``onnx.helper``: no torch, no tracing):

* flat ``ppo``: input ``obs`` (N, D) float32 -> output ``action`` (N, 3) in [-1, 1];
* HDAO and its variants: inputs ``obs`` (N, D) and ``context`` (N, 6: the remaining
  subgoal in the vehicle's yaw frame divided by the subgoal scale, then the mode one-hot)
  -> outputs ``action`` (N, 3, the low level) and ``high`` (N, 6: the high level's raw
  subgoal (3, before tanh) and mode logits (3)). The hierarchy's bookkeeping between
  calls (when to ask the high level, the subgoal target) stays on the host: docs/onnx.md.

Every export is checked with onnxruntime against the controller's own decision path on
10,000 observations (max error <= 1e-5) before the file is written.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError

OPSET = 17
TOLERANCE = 1e-5
N_CHECK = 10_000


def _mlp_nodes(helper: Any, mlp: Any, x: str, prefix: str, inits: list) -> tuple[list, str]:
    """Gemm (+ ReLU between layers) nodes of a NumpyMLP reading ``x``; returns the output."""
    from onnx import numpy_helper

    nodes, h = [], x
    last = len(mlp.weights) - 1
    for i, (w, b) in enumerate(zip(mlp.weights, mlp.biases, strict=True)):
        wn, bn, out = f"{prefix}.w{i}", f"{prefix}.b{i}", f"{prefix}.h{i}"
        inits += [numpy_helper.from_array(np.asarray(w, np.float32), wn),
                  numpy_helper.from_array(np.asarray(b, np.float32), bn)]  # fmt: skip
        nodes.append(helper.make_node("Gemm", [h, wn, bn], [out], transB=1))
        h = out
        if i < last:
            nodes.append(helper.make_node("Relu", [h], [f"{out}.relu"]))
            h = f"{out}.relu"
    return nodes, h


def build_graph(ctrl: Any) -> Any:
    """The ONNX model of a loaded :class:`~auvctl.hdao.policy.PolicyController`."""
    from onnx import TensorProto, helper, numpy_helper

    hier = hasattr(ctrl, "high")
    norm, n = ctrl.norm, ctrl.norm.n
    inits = [
        numpy_helper.from_array(norm.mean, "rms.mean"),
        numpy_helper.from_array(norm.inv, "rms.inv"),
        numpy_helper.from_array(np.array(-norm.clip, np.float32), "clip.lo"),
        numpy_helper.from_array(np.array(norm.clip, np.float32), "clip.hi"),
        numpy_helper.from_array(np.array(-1.0, np.float32), "one.lo"),
        numpy_helper.from_array(np.array(1.0, np.float32), "one.hi"),
    ]
    nodes = [
        helper.make_node("Sub", ["obs", "rms.mean"], ["centred"]),
        helper.make_node("Mul", ["centred", "rms.inv"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "clip.lo", "clip.hi"], ["normalised"]),
    ]
    inputs = [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", n])]
    low_in = "normalised"
    if hier:
        width = ctrl.low.in_features - n
        inputs.append(helper.make_tensor_value_info("context", TensorProto.FLOAT, ["N", width]))
        nodes.append(helper.make_node("Concat", ["normalised", "context"], ["low_in"], axis=1))
        low_in = "low_in"
    net = ctrl.low if hier else ctrl.net
    more, h = _mlp_nodes(helper, net, low_in, "low" if hier else "policy", inits)
    nodes += more + [helper.make_node("Clip", [h, "one.lo", "one.hi"], ["action"])]
    outputs = [helper.make_tensor_value_info("action", TensorProto.FLOAT, ["N", 3])]
    if hier:
        more, h = _mlp_nodes(helper, ctrl.high, "normalised", "high", inits)
        nodes += more + [helper.make_node("Identity", [h], ["high"])]
        outputs.append(helper.make_tensor_value_info("high", TensorProto.FLOAT, ["N", 6]))
    graph = helper.make_graph(nodes, "auvctl_policy", inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.producer_name = "auvctl"
    return model


def _reference(ctrl: Any, obs: np.ndarray, ctx: np.ndarray | None) -> list[np.ndarray]:
    """The controller's own networks on a batch (float32, as its decision path)."""
    norm = ctrl.norm
    z = np.clip((obs.astype(np.float32) - norm.mean) * norm.inv, -norm.clip, norm.clip)
    if ctx is None:
        return [np.clip(ctrl.net(z), -1.0, 1.0)]
    low = np.clip(ctrl.low(np.concatenate([z, ctx], axis=1)), -1.0, 1.0)
    return [low, ctrl.high(z)]


def check(ctrl: Any, model_bytes: bytes, seed: int = 0) -> dict[str, float]:
    """Max error against the controller on ``N_CHECK`` observations and one decision's
    median latency (us) in onnxruntime; UserError beyond ``TOLERANCE``."""
    import onnxruntime as ort

    rng = np.random.default_rng(seed)
    norm = ctrl.norm
    std = 1.0 / norm.inv
    obs = (norm.mean + std * rng.normal(0.0, 1.5, (N_CHECK, norm.n))).astype(np.float32)
    feeds: dict[str, np.ndarray] = {"obs": obs}
    ctx = None
    if hasattr(ctrl, "high"):
        ctx = np.zeros((N_CHECK, ctrl.low.in_features - norm.n), np.float32)
        ctx[:, :3] = rng.uniform(-1.5, 1.5, (N_CHECK, 3))
        ctx[np.arange(N_CHECK), 3 + rng.integers(0, 3, N_CHECK)] = 1.0
        feeds["context"] = ctx
    sess = ort.InferenceSession(model_bytes, providers=["CPUExecutionProvider"])
    got = sess.run(None, feeds)
    ref = _reference(ctrl, obs, ctx)
    err = max(float(np.max(np.abs(g - r))) for g, r in zip(got, ref, strict=True))
    if not err <= TOLERANCE:
        raise UserError(f"the ONNX graph differs from the policy by {err:.2e} (> {TOLERANCE})")
    one = {k: v[:1] for k, v in feeds.items()}
    times = []
    for _ in range(1000):
        t0 = time.perf_counter_ns()
        sess.run(None, one)
        times.append(time.perf_counter_ns() - t0)
    return {"max_error": err, "latency_us": float(np.median(times)) / 1e3}


def export(method: str, weights: str | None, out: Path) -> dict[str, float]:
    """Load ``method``'s policy (shipped or ``weights``), build, check, write ``out``."""
    from auvctl.evaluation.registry import resolve
    from auvctl.hdao.policy import PolicyController

    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
    except ImportError:
        raise UserError(
            "ONNX export needs onnx and onnxruntime: pip install 'auvctl[onnx]'"
        ) from None
    spec = resolve(method, {"weights": weights} if weights else None)
    ctrl = spec.make()
    if not isinstance(ctrl, PolicyController):
        raise UserError(f"{method} is not a policy of the PPO family (ppo, hdao, hdao-*)")
    model = build_graph(ctrl)
    data = model.SerializeToString()
    res = check(ctrl, data)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(out)
    return res


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help="a learned method of the PPO family: ppo, hdao, hdao-...")
    sp.add_argument("--onnx", required=True, metavar="FILE", help="the ONNX file to write")
    sp.add_argument("--weights", help="a policy file stem (default: the shipped policy)")
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.control.base import MethodUnavailable

    try:
        res = export(args.method, args.weights, Path(args.onnx))
    except (MethodUnavailable, ValueError) as exc:
        raise UserError(str(exc).splitlines()[0]) from None
    print(
        f"export: {args.method} -> {args.onnx}; onnxruntime agrees with the policy to "
        f"{res['max_error']:.1e} on {N_CHECK:,} observations; one decision "
        f"{res['latency_us']:.1f} us"
    )
    return 0
