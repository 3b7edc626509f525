"""Malformed or tampered policy files are refused in one line, before anything runs."""

import json
import shutil

import numpy as np
import pytest
from safetensors.numpy import load_file, save_file

from auvctl.control.base import MethodUnavailable
from auvctl.hdao.methods import make_hdao, make_ppo
from auvctl.training.checkpoint import _sha256
from auvctl.training.models import policy_path


def _variant(tmp_path, method="ppo", tensors=None, meta=None, side=None):
    """A copy of the shipped policy of ``method`` with its tensors or sidecar changed,
    re-signed so that only the change itself can be what is refused."""
    src = policy_path(method, None)
    dst = tmp_path / method / "policy"
    dst.parent.mkdir(parents=True)
    t = load_file(str(src) + ".safetensors")
    if tensors:
        tensors(t)
    save_file(t, str(dst) + ".safetensors")
    sidecar = json.loads(src.with_name(src.name + ".json").read_text())
    if meta:
        meta(sidecar["meta"])
    if side:
        side(sidecar)
    sidecar["tensors_sha256"] = _sha256(dst.with_name(dst.name + ".safetensors"))
    dst.with_name(dst.name + ".json").write_text(json.dumps(sidecar))
    return dst


def _refused(make, path, *words):
    with pytest.raises(MethodUnavailable) as e:
        make(weights=path)
    msg = str(e.value)
    assert "\n" not in msg and f"{path}.json" in msg, msg
    for w in words:
        assert w in msg, msg
    return msg


def _set(key, value):
    def f(t):
        t[key] = value

    return f


CASES = {
    "no_meta": ({"side": lambda s: s.pop("meta")}, ["no meta.config"]),
    "world_change": (
        {"meta": lambda m: m["config"].update(env={"obstacles": {"count": [0, 0]}})},
        ["meta.config.env sets obstacles", "may not change"],
    ),
    "time_limit": ({"meta": lambda m: m["config"].update(env={"time_limit": 1e6})}, ["time_limit"]),
    "action_repeat": ({"meta": lambda m: m["config"].update(action_repeat=0)}, ["action_repeat"]),
    "obs_dim": ({"meta": lambda m: m.update(obs_dim=75)}, ["meta.obs_dim is 75", "expected 74"]),
    "head_2_outputs": (
        {
            "tensors": lambda t: t.update(
                {
                    "actor.mean.weight": t["actor.mean.weight"][:2],
                    "actor.mean.bias": t["actor.mean.bias"][:2],
                }
            )
        },
        ["actor.mean.weight", "(2, 128)", "expected (3, 128)"],
    ),
    "head_9_outputs": (
        {"tensors": lambda t: t.update({"actor.mean.weight": np.zeros((9, 128), np.float32)})},
        ["expected (3, 128)"],
    ),
    "input_127": (
        {"tensors": lambda t: t.update({"actor.body.0.weight": np.zeros((256, 127), np.float32)})},
        ["actor.body.0.weight", "expected (256, 74)"],
    ),
    "rms_71": ({"tensors": _set("rms.mean", np.zeros(71, np.float32))}, ["rms.mean", "(74,)"]),
    "int_dtype": (
        {"tensors": lambda t: t.update({"actor.mean.bias": np.zeros(3, np.int32)})},
        ["dtype int32", "expected float"],
    ),
    "zero_var": ({"tensors": _set("rms.var", np.zeros(74, np.float32))}, ["rms.var", "<= 0"]),
    "negative_var": ({"tensors": _set("rms.var", -np.ones(74, np.float32))}, ["rms.var"]),
    "nan_weight": (
        {"tensors": lambda t: t["actor.body.0.weight"].__setitem__((0, 0), np.nan)},
        ["NaN or inf"],
    ),
    "extra_layer": (
        {"tensors": _set("actor.body.6.weight", np.zeros((128, 128), np.float32))},
        ["unexpected layers actor.body.6"],
    ),
    "missing_tensor": ({"tensors": lambda t: t.pop("actor.mean.bias")}, ["actor.mean.bias"]),
    "bad_config": ({"meta": lambda m: m.update(config=[])}, ["no meta.config"]),
    "bad_risk": ({"meta": lambda m: m["config"].update(env={"risk": "bogus"})}, ["not usable"]),
    "bad_hidden": ({"meta": lambda m: m["config"].update(actor_hidden="abc")}, ["actor_hidden"]),
    "bad_observation": (
        {"meta": lambda m: m["config"].update(env={"observation": {"k_nearest": "x"}})},
        ["not usable"],
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_malformed_flat_policy_is_refused_in_one_line(tmp_path, case):
    kw, words = CASES[case]
    _refused(make_ppo, _variant(tmp_path, **kw), *words)


def test_a_malformed_hdao_policy_is_refused(tmp_path):
    p = _variant(tmp_path, "hdao", tensors=_set("actor_h.mode.bias", np.zeros(2, np.float32)))
    _refused(make_hdao, p, "actor_h.mode.bias", "expected (3,)")
    p = _variant(tmp_path / "b", "hdao", meta=lambda m: m["config"].update(subgoal_scale=[0, 1]))
    _refused(make_hdao, p, "subgoal_scale")


def test_an_allowed_sidecar_change_is_another_policy_identity(tmp_path):
    """Settings a policy may carry still enter its identity (and compare's hashes)."""
    shipped = make_ppo()
    same = make_ppo(weights=_variant(tmp_path / "a"))
    other = make_ppo(weights=_variant(tmp_path / "b", meta=lambda m: m["config"].update(
        action_repeat=4)))  # fmt: skip
    assert same.weights_sha256 == shipped.weights_sha256
    assert other.weights_sha256 != shipped.weights_sha256


def test_compare_reports_a_refused_policy_and_runs_the_rest(tmp_path):
    from auvctl.evaluation.compare import CompareSettings, run_compare

    bad = _variant(tmp_path, meta=lambda m: m["config"].update(env={"obstacles": {}}))
    lines = []
    s = CompareSettings(["static"], ["ppo", "apf"], runs=1, out=tmp_path / "out", workers=1,
                        progress=False, method_options={"ppo": {"weights": str(bad)}})  # fmt: skip
    res = run_compare(s, log=lines.append)
    assert "ppo" in res["unavailable"] and any("may not change" in ln for ln in lines)
    assert res["episodes_total"] == 1


def test_a_shipped_policy_copy_loads(tmp_path):
    dst = tmp_path / "p"
    src = policy_path("ppo", None)
    for ext in (".json", ".safetensors"):
        shutil.copy(str(src) + ext, str(dst) + ext)
    assert make_ppo(weights=dst).weights_sha256 == make_ppo().weights_sha256
