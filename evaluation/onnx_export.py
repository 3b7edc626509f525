"""``auvctl export METHOD --onnx FILE``: a trained policy as an ONNX graph.

The graph holds the observation normalisation (where the policy has one) and the
networks, written node by node from the verified policy file (``onnx.helper``: no torch,
no tracing):

* flat ``ppo``: input ``obs`` (N, D) float32 -> output ``action`` (N, 3) in [-1, 1];
* HDAO and its variants: inputs ``obs`` (N, D) and ``context`` (N, 6: the remaining
  subgoal in the vehicle's yaw frame divided by the subgoal scale, then the mode one-hot)
  -> outputs ``action`` (N, 3, the low level) and ``high`` (N, 6: the high level's raw
  subgoal (3, before tanh) and mode logits (3)). The hierarchy's bookkeeping between
  calls (when to ask the high level, the subgoal target) stays on the host: docs/onnx.md.
* ``capf-td3``: input ``obs`` (N, D + 3: the observation, then sin and cos of the C-APF
  heading error and its pitch command over ``gamma_max``) -> output ``correction``
  (N, 3) in [-1, 1] (heading, pitch and speed offsets). The potential field and the
  autopilots around the actor are not networks and stay on the host.

The kind of graph follows from the controller's attributes (``norm`` and ``net``: flat;
``norm``, ``low`` and ``high``: HDAO; ``actor`` and ``layer``: C-APF-TD3), so this module
imports no controller.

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


def kind_of(ctrl: Any) -> str:
    """``"flat"``, ``"hier"`` (HDAO's two levels) or ``"td3"``; UserError otherwise."""
    if hasattr(ctrl, "norm") and hasattr(ctrl, "high") and hasattr(ctrl, "low"):
        return "hier"
    if hasattr(ctrl, "norm") and hasattr(ctrl, "net"):
        return "flat"
    if hasattr(ctrl, "actor") and hasattr(ctrl, "layer"):
        return "td3"
    raise UserError(
        f"{getattr(ctrl, 'name', ctrl)} is not a learned policy "
        "(export ppo, hdao, hdao-... or capf-td3)"
    )


def _bounds(numpy_helper: Any, lo: float, hi: float, name: str) -> list:
    return [numpy_helper.from_array(np.array(lo, np.float32), f"{name}.lo"),
            numpy_helper.from_array(np.array(hi, np.float32), f"{name}.hi")]  # fmt: skip


def _input_nodes(ctrl: Any, kind: str, helper: Any, inits: list) -> tuple[list, list, str]:
    """Inputs and the normalisation nodes; returns (inputs, nodes, the networks' input)."""
    from onnx import TensorProto, numpy_helper

    if kind == "td3":
        n = ctrl.actor.in_features
        return [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", n])], [], "obs"
    norm, n = ctrl.norm, ctrl.norm.n
    inits += [numpy_helper.from_array(norm.mean, "rms.mean"),
              numpy_helper.from_array(norm.inv, "rms.inv")]  # fmt: skip
    inits += _bounds(numpy_helper, -norm.clip, norm.clip, "clip")
    nodes = [
        helper.make_node("Sub", ["obs", "rms.mean"], ["centred"]),
        helper.make_node("Mul", ["centred", "rms.inv"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "clip.lo", "clip.hi"], ["normalised"]),
    ]
    inputs = [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["N", n])]
    if kind == "hier":
        width = ctrl.low.in_features - n
        inputs.append(helper.make_tensor_value_info("context", TensorProto.FLOAT, ["N", width]))
        nodes.append(helper.make_node("Concat", ["normalised", "context"], ["low_in"], axis=1))
        return inputs, nodes, "low_in"
    return inputs, nodes, "normalised"


#: per kind of graph: the controller's attribute holding the (first) network, its prefix
_NETWORK = {"flat": ("net", "policy"), "hier": ("low", "low"), "td3": ("actor", "actor")}


def build_graph(ctrl: Any) -> Any:
    """The ONNX model of a loaded learned controller (:func:`kind_of` says which graph)."""
    from onnx import TensorProto, helper, numpy_helper

    kind = kind_of(ctrl)
    inits: list = []
    inputs, nodes, x = _input_nodes(ctrl, kind, helper, inits)
    if kind != "td3":
        inits += _bounds(numpy_helper, -1.0, 1.0, "one")
    attr, prefix = _NETWORK[kind]
    more, h = _mlp_nodes(helper, getattr(ctrl, attr), x, prefix, inits)
    nodes += more
    first = "correction" if kind == "td3" else "action"
    if kind == "td3":  # the actor's own output layer: tanh
        nodes.append(helper.make_node("Tanh", [h], [first]))
    else:  # the PPO family's deterministic action: the mean, clipped to the action box
        nodes.append(helper.make_node("Clip", [h, "one.lo", "one.hi"], [first]))
    outputs = [helper.make_tensor_value_info(first, TensorProto.FLOAT, ["N", 3])]
    if kind == "hier":
        more, h = _mlp_nodes(helper, ctrl.high, "normalised", "high", inits)
        nodes += more + [helper.make_node("Identity", [h], ["high"])]
        outputs.append(helper.make_tensor_value_info("high", TensorProto.FLOAT, ["N", 6]))
    graph = helper.make_graph(nodes, "auvctl_policy", inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.producer_name = "auvctl"
    helper.set_model_props(model, deployment_metadata(ctrl, kind))
    return model


def deployment_metadata(ctrl: Any, kind: str) -> dict[str, str]:
    """What a host needs beside the networks, from the policy file (strings: ONNX metadata,
    read with ``InferenceSession.get_modelmeta().custom_metadata_map``): ``action_repeat``
    (environment steps per decision) and, for HDAO, ``subgoal_scale`` (3 floats, m, comma
    separated), ``subgoal_lead`` (m), ``subgoal_reached`` (m) and ``macro_steps``."""
    cfg = getattr(ctrl, "config", None)
    out: dict[str, str] = {}
    if cfg is not None and hasattr(cfg, "action_repeat"):
        out["action_repeat"] = str(int(cfg.action_repeat))
    if kind == "hier":
        out["subgoal_scale"] = ",".join(repr(float(v)) for v in ctrl.scale)
        out["subgoal_lead"] = repr(float(cfg.subgoal_lead))
        out["subgoal_reached"] = repr(float(cfg.subgoal_reached))
        out["macro_steps"] = str(int(cfg.macro_steps))
    return out


def _reference(ctrl: Any, obs: np.ndarray, ctx: np.ndarray | None) -> list[np.ndarray]:
    """The controller's own networks on a batch (float32, as its decision path)."""
    if kind_of(ctrl) == "td3":
        return [ctrl.actor(obs)]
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
    kind = kind_of(ctrl)
    if kind == "td3":  # observations and the guidance's entries are O(1) by design
        obs = rng.normal(0.0, 1.0, (N_CHECK, ctrl.actor.in_features)).astype(np.float32)
    else:
        norm = ctrl.norm
        std = 1.0 / norm.inv
        obs = (norm.mean + std * rng.normal(0.0, 1.5, (N_CHECK, norm.n))).astype(np.float32)
    feeds: dict[str, np.ndarray] = {"obs": obs}
    ctx = None
    if kind == "hier":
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

    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
    except ImportError:
        raise UserError(
            "ONNX export needs onnx and onnxruntime: pip install 'auvctl[onnx]'"
        ) from None
    spec = resolve(method, {"weights": weights} if weights else None)
    ctrl = spec.make()
    model = build_graph(ctrl)
    data = model.SerializeToString()
    res = check(ctrl, data)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(out)
    return res


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help="a learned method: ppo, hdao, hdao-..., capf-td3")
    sp.add_argument("--onnx", required=True, metavar="FILE", help="the ONNX file to write")
    sp.add_argument("--weights", help="a policy file stem (default: the shipped policy)")
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.control.base import MethodUnavailable
    from auvctl.safeio import check_writable

    check_writable(Path(args.onnx), "--onnx")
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
