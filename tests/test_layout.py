"""The environment's layouts are defined once and the engine, kernels and snapshot follow them."""

import numpy as np
import pytest

from auvctl.env import layout as L
from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore, kernel_parameters


def test_layout_sizes_and_names():
    for k in (1, 5, 8):
        names = L.observation_names(k)
        assert len(names) == L.observation_size(k) == L.N_AUV + L.N_OBSF * k + L.N_CURRENT
        assert len(set(names)) == len(names)
    assert L.observation_size(5) == 74
    assert len(L.FLOAT_PARAMETERS) == L.N_FP and len(set(L.FLOAT_PARAMETERS)) == L.N_FP
    assert L.OUTCOMES[L.COLLISION] == "collision" and L.OUTCOMES[L.TIMEOUT] == "timeout"
    assert L.REWARD_TERMS[L.T_TERMINAL] == "terminal"


def test_kernel_parameters_are_packed_by_name():
    cfg = make_config("high-speed", risk="tcpa", observation={"k_nearest": 3})
    fp, ip = kernel_parameters(cfg, 1234)
    sc = cfg.scenario
    assert fp[L.FP_SENSE] == sc.sensing_range and fp[L.FP_DT] == sc.dt
    assert fp[L.FP_HI_Z] == sc.box.hi[2] and fp[L.FP_SCALE_GOAL] == L.SCALE_GOAL
    assert fp[L.FP_TCPA_SCALE] == cfg.risk_config.tcpa_scale
    assert ip[L.IP_RISK] == L.RISK_IDS["tcpa"] and ip[L.IP_K_NEAR] == 3
    assert ip[L.IP_MAX_STEPS] == 1234


def _core():
    core = AUVAvoidCore(make_config("low-speed"), n=2)
    for i in range(2):
        core.reset_env(i, 10 + i)
    core.refresh()
    return core


def test_outcome_codes_reach_the_kernel():
    """A vehicle placed inside an obstacle collides, one at the goal succeeds: the kernel's
    codes (compile-time constants) are the layout's (a stale numba cache fails here)."""
    core = _core()
    core.sim.x[0, :3] = core.obstacles.pos[0, 0]
    core.sim.x[1, :3] = core.goal[1]
    core.refresh()
    assert core.outcome.tolist() == [L.COLLISION, L.SUCCESS]
    assert core._done[:, 0].tolist() == [True, True]
    assert core.terms["terminal"][0] == core.config.reward.r_collision


def test_snapshot_lists_its_fields_and_restore_refuses_a_mismatch():
    core = _core()
    core.step(np.zeros((2, 3)))
    snap = core.snapshot()
    other = _core()
    other.restore(snap)
    assert np.array_equal(other.observe(), core.observe())
    for k in snap:
        np.testing.assert_array_equal(other.snapshot()[k], snap[k])
    with pytest.raises(ValueError, match=r"missing.*obstacles\.pos"):
        other.restore({k: v for k, v in snap.items() if k != "obstacles.pos"})
    with pytest.raises(ValueError, match=r"unknown.*core\.extra"):
        other.restore({**snap, "core.extra": np.zeros(2)})
    with pytest.raises(ValueError, match=r"core\.u_hi differs"):
        other.restore({**snap, "core.u_hi": snap["core.u_hi"] * 2})
    with pytest.raises(ValueError, match=r"core\.steps is"):
        other.restore({**snap, "core.steps": snap["core.steps"].astype(float)})
    before = other.snapshot()
    with pytest.raises(ValueError):
        other.restore({**snap, "core.u_lo": snap["core.u_lo"] + 1})
    for k, v in before.items():  # a refused restore changed nothing
        np.testing.assert_array_equal(other.snapshot()[k], v)


def test_a_kernel_compiled_with_another_layout_is_refused(monkeypatch):
    from auvctl.env import evaluate

    evaluate.check_compiled_layout()  # today's kernels: fine
    monkeypatch.setattr(evaluate, "LAYOUT_KEY", evaluate.LAYOUT_KEY + 1)  # layout edited
    with pytest.raises(RuntimeError, match=r"delete .*evaluate"):
        evaluate.check_compiled_layout()
