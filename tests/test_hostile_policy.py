"""Policy sidecars that are huge, endless, deeply nested or set impossible values: one
line each (MethodUnavailable), never a traceback or a silent change."""

import math
import os

import pytest
from test_policy_files import _refused, _variant

from auvctl.hdao.methods import make_ppo


def _env(**env):
    return {"meta": lambda m: m["config"].update(env=env)}


@pytest.mark.parametrize(
    "env,words",
    [
        ({"observation": {"clip": math.nan}}, ["observation.clip is nan"]),
        ({"observation": {"clip": -1.0}}, ["observation.clip is -1.0"]),
        ({"observation": {"k_nearest": 10**9}}, ["observation.k_nearest"]),
        ({"reward": {"lambda_1": math.nan}}, ["reward.lambda_1 is nan"]),
        ({"risk_config": {"dcpa_range": -1.0}}, ["risk_config.dcpa_range"]),
    ],
)
def test_impossible_environment_values_are_refused(tmp_path, env, words):
    _refused(make_ppo, _variant(tmp_path, **_env(**env)), *words)


def _sidecar(tmp_path):
    p = _variant(tmp_path)
    return p, p.with_name(p.name + ".json")


def test_a_sidecar_linked_to_proc_self_mem_is_refused(tmp_path):
    p, js = _sidecar(tmp_path)
    js.unlink()
    js.symlink_to("/proc/self/mem")
    _refused(make_ppo, p, "cannot read")


def test_a_deeply_nested_sidecar_is_refused(tmp_path):
    p, js = _sidecar(tmp_path)
    js.write_text("[" * 200_000)
    _refused(make_ppo, p, "nests too deeply")


def test_a_huge_sidecar_is_refused_before_it_is_parsed(tmp_path):
    p, js = _sidecar(tmp_path)
    with js.open("a") as fh:
        fh.write(" " * (5 * 2**20))
    _refused(make_ppo, p, "more than the 4,194,304")


def test_tensors_linked_to_dev_zero_are_refused(tmp_path):
    p, _ = _sidecar(tmp_path)
    st = p.with_name(p.name + ".safetensors")
    os.unlink(st)
    st.symlink_to("/dev/zero")
    with pytest.raises(Exception) as e:
        make_ppo(weights=p)
    assert "not a regular file" in str(e.value) and "\n" not in str(e.value)
