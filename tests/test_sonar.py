"""Sonar and tracker (auvctl.world.sonar): controllers see tracks, the metrics the truth."""

import math

import numpy as np
import pytest

from auvctl.control import present
from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.world import sonar as S
from auvctl.world.scenarios import get_scenario


def _core(seeds=(4, 5, 4), **sonar):
    sc = get_scenario("static").with_overrides(sonar={"mode": "sonar", **sonar})
    core = AUVAvoidCore(make_config(sc), n=len(seeds))
    for i, s in enumerate(seeds):
        core.reset_env(i, s)
    core.refresh()
    return core


def _fly(core, steps):
    for _ in range(steps):
        core.step(np.tile([0.4, 0.0, 0.0], (core.n, 1)))


def test_perfect_sensing_is_the_default_and_adds_nothing():
    core = AUVAvoidCore(make_config("static"), n=1)
    assert not core.perception.active and not any(
        k.startswith("perception") for k in core.snapshot()
    )


def test_tracks_follow_the_obstacles_in_view_only():
    core = _core(false_rate=0.0, p_detect=1.0)
    _fly(core, 30)  # six pings
    info = core.info(0)
    told, truth = present(info["obstacles"]), present(info["truth"]["obstacles"])
    assert 0 < len(told["radius"]) <= len(truth["radius"])
    x = core.sim.x[0]
    for p, r in zip(told["pos"], told["radius"], strict=True):
        err = np.linalg.norm(truth["pos"] - p, axis=1)
        j = int(np.argmin(err))
        assert err[j] < 1.5 and abs(r - truth["radius"][j]) < 0.5 * truth["radius"][j]
        d = p - x[:3]
        bearing = math.atan2(d[1], d[0]) - x[5]
        assert abs((bearing + math.pi) % (2 * math.pi) - math.pi) < math.radians(75)
    # behind the vehicle nothing is tracked: an obstacle placed there never appears
    behind = x[:3] - 8.0 * np.array([math.cos(x[5]), math.sin(x[5]), 0.0])
    core.obstacles.pos[0, 0] = behind
    _fly(core, 20)
    told = present(core.info(0)["obstacles"])["pos"]
    assert np.all(np.linalg.norm(told - core.obstacles.pos[0, 0], axis=1) > 2.0)


def test_contacts_are_seeded_by_the_episode():
    core = _core()
    _fly(core, 40)
    a, c = core.perception.tracks[0], core.perception.tracks[2]
    assert np.array_equal(a, c)  # the same episode: the same detections and tracks
    assert not np.array_equal(a, core.perception.tracks[1])


def test_the_metrics_use_the_truth_and_the_controller_the_tracks():
    core = _core(p_detect=0.0, false_rate=0.0)  # a blind sonar
    _fly(core, 10)
    info = core.info(0)
    seen, real = present(info["obstacles"]), present(info["truth"]["obstacles"])
    assert len(seen["radius"]) == 0 and len(real["radius"]) > 0
    assert info["min_clearance"] == math.inf  # nothing perceived
    assert info["truth"]["min_clearance"] < math.inf
    obs = core.observe()[0]
    assert np.all(obs[21:71] == 0.0)  # every obstacle slot of the observation is padding


def test_tracks_survive_a_snapshot():
    a = _core()
    _fly(a, 12)
    b = _core(seeds=(7, 8, 9))
    b.restore(a.snapshot())
    _fly(a, 12)
    _fly(b, 12)
    assert np.array_equal(a.perception.tracks, b.perception.tracks)
    assert np.array_equal(a.observe(), b.observe())


def test_the_filter_algebra():
    s = np.array([[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 2.0]])
    assert np.allclose(S._inv3(s) @ s, np.eye(3), atol=1e-12)
    tr = np.zeros(S.N_T)
    P = tr[S.T_P : S.T_P + 36].reshape(6, 6)
    np.fill_diagonal(P, [4.0, 4.0, 4.0, 1.0, 1.0, 1.0])
    tr[S.T_ALIVE] = 1.0
    before = np.trace(P[:3, :3])
    S._update(tr, np.array([1.0, 0.0, 0.0, 1.0, 1.0]))
    assert np.trace(tr[S.T_P : S.T_P + 36].reshape(6, 6)[:3, :3]) < before  # surer
    assert tr[S.T_X] == pytest.approx(0.8)  # 4 / (4 + 1) of the way to the detection


def test_bad_sonar_settings_are_refused():
    with pytest.raises(ValueError, match="choose from perfect, sonar"):
        S.SonarConfig(mode="radar")
    with pytest.raises(ValueError, match="p_detect"):
        S.SonarConfig(p_detect=1.5)
    with pytest.raises(ValueError, match=">= 0"):
        S.SonarConfig(sigma_range=-1.0)


def test_phantoms_are_rare_and_info_survives_a_restore():
    sc = get_scenario("high-speed").with_overrides(sonar={"mode": "sonar"})
    core = AUVAvoidCore(make_config(sc), n=8)
    for i in range(8):
        core.reset_env(i, 30 + i)
    core.refresh()
    far = total = 0
    for k in range(300):
        core.step(np.tile([0.5, 0.0, 0.0], (8, 1)))
        if k % 25 == 24:
            for i in range(8):
                inf = core.info(i)
                told, truth = present(inf["obstacles"]), present(inf["truth"]["obstacles"])
                for p in told["pos"]:
                    gap = np.linalg.norm(truth["pos"] - p, axis=1) - truth["radius"]
                    far += gap.min() > 3.0
                    total += 1
    assert total > 20 and far <= 0.1 * total  # few tracks far from every real obstacle
    snap = core.snapshot()
    again = AUVAvoidCore(make_config(sc), n=8)
    again.restore(snap)
    assert again.info(0)["min_clearance"] == core.info(0)["min_clearance"]


def test_a_controller_gets_neither_truth_nor_reward_terms():
    from auvctl.env.episode import controller_view

    core = _core()
    view = controller_view(core.info(0))
    assert "truth" not in view and "reward_terms" not in view
