"""auvctl export METHOD --onnx FILE: the graph is the policy (checked with onnxruntime)."""

import numpy as np
import pytest
from conftest import assert_user_error

from auvctl.cli import main

ort = pytest.importorskip("onnxruntime")


def test_exported_ppo_acts_as_the_controller(tmp_path):
    from auvctl.evaluation.registry import resolve

    out = tmp_path / "ppo.onnx"
    assert main(["export", "ppo", "--onnx", str(out)]) == 0
    ctrl = resolve("ppo").make()
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    rng = np.random.default_rng(3)
    obs = (ctrl.norm.mean + rng.normal(0, 1, (20, ctrl.norm.n)) / ctrl.norm.inv).astype(np.float32)
    got = sess.run(None, {"obs": obs})[0]
    want = np.array([ctrl.decide(o.astype(np.float64), {}) for o in obs])
    assert np.abs(got - want).max() <= 1e-5


def test_exported_hdao_has_both_levels(tmp_path):
    out = tmp_path / "hdao.onnx"
    assert main(["export", "hdao", "--onnx", str(out)]) == 0
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    names = [i.name for i in sess.get_inputs()], [o.name for o in sess.get_outputs()]
    assert names == (["obs", "context"], ["action", "high"])


def test_a_wrong_graph_is_caught(tmp_path):
    from auvctl.errors import UserError
    from auvctl.evaluation.registry import resolve
    from auvctl.hdao.onnx_export import build_graph, check

    ctrl = resolve("ppo").make()
    model = build_graph(ctrl)
    w = model.graph.initializer[6]  # the first layer's weights
    w.float_data[:] = []
    raw = bytearray(w.raw_data)
    raw[0:4] = np.float32(3.0).tobytes()
    w.raw_data = bytes(raw)
    with pytest.raises(UserError, match="differs from the policy"):
        check(ctrl, model.SerializeToString())


def test_export_refuses_what_it_cannot_export(tmp_path):
    assert_user_error(["export", "rmpc", "--onnx", str(tmp_path / "x.onnx")], tmp_path,
                      match="not a policy of the PPO family")  # fmt: skip
    assert not (tmp_path / "x.onnx").exists()
