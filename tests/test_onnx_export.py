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


def test_exported_capf_td3_gives_the_controllers_corrections_in_an_episode(tmp_path):
    """The actor's graph, fed what the controller's actor is fed in a real episode (the
    observation and the C-APF entries), gives the correction the controller applies."""
    from auvctl.env import make_config
    from auvctl.env.episode import controller_config, controller_view, play_episode
    from auvctl.env.gym_env import AUVAvoidEnv
    from auvctl.evaluation.registry import resolve
    from auvctl.world.scenarios import get_scenario

    out = tmp_path / "capf.onnx"
    assert main(["export", "capf-td3", "--onnx", str(out)]) == 0
    sess = ort.InferenceSession(str(out), providers=["CPUExecutionProvider"])
    assert [o.name for o in sess.get_outputs()] == ["correction"]
    ctrl = resolve("capf-td3").make()
    env = AUVAvoidEnv(config=make_config(get_scenario("low-speed"), **ctrl.env_overrides))
    seen, actor = [], ctrl.actor

    def spy(x):  # the controller's own (single-sample, compiled) decision
        y = actor(x)
        seen.append((np.array(x, np.float32), y.copy()))
        return y

    ctrl.actor = spy

    def on_reset(info):
        ctrl.reset(5, {**controller_view(info), "config": controller_config(env.config)})

    play_episode(env, ctrl.act, 5, on_reset=on_reset, catch=False)
    assert len(seen) > 20
    x = np.stack([a for a, _ in seen])
    want = np.stack([b for _, b in seen])
    assert np.abs(sess.run(None, {"obs": x})[0] - want).max() <= 1e-5


def test_a_wrong_graph_is_caught(tmp_path):
    from auvctl.errors import UserError
    from auvctl.evaluation.onnx_export import build_graph, check
    from auvctl.evaluation.registry import resolve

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
                      match="not a learned policy")  # fmt: skip
    assert not (tmp_path / "x.onnx").exists()
