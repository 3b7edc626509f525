"""The safety layer (auvctl.control.shield) and its ``METHOD+shield`` registry names."""

import json
import math

import numpy as np
import pytest

from auvctl.control import Controller
from auvctl.control.shield import Shield, ShieldConfig, threat_ahead
from auvctl.evaluation import registry
from auvctl.evaluation.registry import resolve, split_seed
from auvctl.evaluation.runner import EpisodeTask, run_episode
from auvctl.seeds import episode_seed
from auvctl.world import get_scenario

BOX = np.array([-60.0, 60.0, -60.0, 60.0, 2.0, 50.0])


def _state(pos=(0.0, 0.0, 20.0), psi=0.0, theta=0.0, u=1.5):
    x = np.zeros(12)
    x[:3], x[4], x[5], x[6] = pos, theta, psi, u
    return x


@pytest.mark.parametrize("kernel", ["compiled", "python"])
def test_threat_ahead_sees_approaches_and_boundaries(kernel):
    f = threat_ahead if kernel == "compiled" else getattr(threat_ahead, "py_func", threat_ahead)
    x = _state()

    def t(*a, **k):
        return f(x, np.array([a[0]], dtype=float), np.array([k.get("vel", (0, 0, 0))], float),
                 np.array([1.0]), np.array([k.get("active", True)]), 0.8, 5.0, 2.5, BOX,
                 k.get("margin", -1.0))  # fmt: skip

    # 10 m ahead, closing at 1.5 m/s: 2.5 m apart after 5 s, 0.7 m of clearance
    assert t((10.0, 0.0, 20.0))
    assert not t((10.0, 0.0, 20.0), active=False)  # a padding slot is nobody
    assert not t((30.0, 0.0, 20.0))  # 22.5 m apart after the look-ahead
    assert not t((-6.0, 0.0, 20.0))  # behind and receding: clearance only grows
    assert not t((10.0, 8.0, 20.0))  # passes 8 m abeam: 6.2 m of clearance
    # an obstacle coming at the vehicle from the side, on a collision course
    assert t((3.0, 6.0, 20.0), vel=(0.0, -1.5, 0.0))
    # the workspace: 3 m above the bottom, diving at 1.5 m/s for 5 s
    deep = _state(pos=(0.0, 0.0, 47.0), theta=-0.5)
    g = np.array([[0.0, 0.0, 0.0]])
    args = (g + 100.0, g, np.array([1.0]), np.array([False]), 0.8, 5.0, 2.5, BOX)
    assert f(deep, *args, 1.0)
    assert not f(deep, *args, -1.0)  # boundary check off
    assert not f(_state(pos=(0.0, 0.0, 30.0), theta=-0.5), *args, 1.0)


def test_shield_config_is_checked():
    bad_settings = [
        {"clearance": -1.0},
        {"hold": math.nan},
        {"look_ahead": "5"},
        {"engage_cti": 0.0},
        {"engage_cti": 1.5},
        {"boundary_margin": math.inf},
        {"boundary_margin": -1.0},  # off is null, not a negative margin
        {"clearance": True},
        {"engage_cti": True},
        {"hold": 1e308},
        {"clearance": 10**400},
    ]
    for bad in bad_settings:
        with pytest.raises(ValueError, match="shield: "):
            ShieldConfig(**bad)
    assert ShieldConfig(boundary_margin=None, engage_cti=0.4).engage_cti == 0.4


class _Const(Controller):
    def __init__(self, value):
        self.value, self.resets, self.calls = value, 0, 0

    def reset(self, seed, world):
        self.resets += 1

    def act(self, obs, info):
        self.calls += 1
        return np.full(3, self.value)


def _info(obstacle_x):
    return {"auv_state": _state(), "cti_max": 0.0,
            "obstacles": {"pos": np.array([[obstacle_x, 0.0, 20.0]]), "vel": np.zeros((1, 3)),
                          "radius": np.array([1.0]), "active": np.array([True])}}  # fmt: skip


def test_shield_hands_over_holds_and_hands_back():
    primary, fallback = _Const(0.0), _Const(1.0)
    sh = Shield(primary, fallback, ShieldConfig(hold=1.0))
    sh.reset(0, {})
    assert fallback.resets == 1
    far, near = _info(40.0), _info(10.0)
    assert sh.act(None, far)[0] == 0.0 and fallback.calls == 0  # no threat: the primary
    assert sh.act(None, near)[0] == 1.0 and fallback.resets == 2  # taken over, reset
    # the threat is gone at once, but the fallback holds for 1 s (10 steps of 0.1 s)
    held = [sh.act(None, far)[0] for _ in range(12)]
    assert held[:9] == [1.0] * 9 and held[9:] == [0.0] * 3
    assert primary.calls == 14  # the primary saw every step
    stats = sh.episode_stats()
    assert stats["shield_engagements"] == 1.0
    assert stats["shield_share"] == pytest.approx(10 / 14)
    # a reset without the world's configuration forgets the last episode's box
    sh.reset(0, {"config": type("C", (), {"scenario": get_scenario("static")})()})
    assert np.isfinite(sh._box).all()
    sh.reset(0, {})
    assert np.isnan(sh._box).all() and not sh.engaged
    # a CTI trigger, when asked for
    cti = Shield(_Const(0.0), _Const(1.0), ShieldConfig(engage_cti=0.5))
    cti.reset(0, {})
    assert cti.act(None, {**far, "cti_max": 0.6})[0] == 1.0
    with pytest.raises(ValueError, match="environment overrides"):
        bad = _Const(1.0)
        bad.env_overrides = {"risk": "dcpa"}
        Shield(primary, bad)


def test_registry_names_shielded_methods():
    names = list(registry.available_methods())
    assert names[names.index("hdao") + 1] == "hdao+shield"
    spec = resolve("ppo-seed2+shield", {"clearance": 3.0})
    assert spec.options == {"primary": "ppo-seed2", "clearance": 3.0}
    assert split_seed("hdao-seed3+shield") == ("hdao+shield", 3)
    assert split_seed("apf+shield") == ("apf+shield", None)
    for bad in ("nope+shield", "hdao+shield+shield", "+shield"):
        with pytest.raises(ValueError, match=r"unknown method|is not allowed"):
            resolve(bad)
    with pytest.raises(TypeError, match="not a safety-layer setting"):
        resolve("apf+shield", {"gain": 1.0}).make()
    ctrl = resolve("apf+shield").make()
    assert isinstance(ctrl, Shield) and ctrl.name == "apf+shield"


def test_a_shielded_episode_records_its_hand_overs():
    sc = get_scenario("high-speed")
    task = EpisodeTask(resolve("apf+shield"), sc, 0, episode_seed("compare", 5, sc.name, 0))
    row = run_episode(task).row
    stats = json.loads(row["controller_stats"])
    assert 0.0 <= stats["shield_share"] <= 1.0 and stats["shield_engagements"] >= 0.0
    assert row["method"] == "apf+shield"


def _table_script(*args):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "scripts" / "shield_table.py"
    return subprocess.run([sys.executable, str(script), *map(str, args)],
                          capture_output=True, text=True, timeout=120)  # fmt: skip


def test_the_dev_table_pools_folders_and_refuses_evaluation_seeds(tmp_path):
    from auvctl.evaluation.compare import CompareSettings, run_compare

    def compare(out, seed):
        run_compare(CompareSettings(scenarios=["static"], methods=["apf", "apf+shield"], runs=1,
                                    seed=seed, out=out, workers=1, progress=False,
                                    trajectory_runs=0), log=lambda m: None)  # fmt: skip

    compare(tmp_path / "a", 5)
    compare(tmp_path / "b", 6)
    p = _table_script(tmp_path / "a", tmp_path / "b")
    assert p.returncode == 0, p.stderr
    rows = p.stdout.splitlines()[2:]
    assert [r.split(" | ")[0] for r in rows] == ["| apf", "| apf+shield"]
    assert rows[1].endswith(" |") and rows[1].split(" | ")[-1].strip(" |") != ""
    compare(tmp_path / "c", 2026)
    p = _table_script(tmp_path / "c")
    assert p.returncode != 0 and "evaluation seed" in p.stderr
    p = _table_script(tmp_path / "a", tmp_path / "a")  # the same episodes twice
    assert p.returncode != 0 and "different base seeds" in p.stderr


@pytest.mark.parametrize(
    "args, match",
    [
        (["--methods", "nope+shield"], "unknown method 'nope'"),
        (
            ["--methods", "apf+shield", "--method-option", "apf+shield.clearance=-1"],
            "clearance must be a number in [0, 10000], got -1",
        ),
        (
            ["--methods", "apf+shield", "--method-option", "apf+shield.primary=rmpc"],
            "named by the name",
        ),
        (["--methods", "hdao+shield+shield"], "takes the safety layer once"),
        (["--methods", "apf,+shield"], "method name '+shield' is not allowed"),
        (
            ["--methods", "apf+shield", "--method-option", "apf+shield.hold=1e308"],
            "hold must be a number",
        ),
        (
            ["--methods", "apf+shield", "--method-option", "apf+shield.gain=1"],
            "not a safety-layer setting",
        ),
    ],
)
def test_bad_shield_input_is_one_line(args, match, tmp_path):
    from conftest import assert_user_error

    assert_user_error(["compare", "--runs", "1", "--scenarios", "static", "--out",
                       str(tmp_path / "o"), *args], tmp_path, match)  # fmt: skip
