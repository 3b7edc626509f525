import math

import numpy as np
import pytest

from auvctl.world import (
    SCENARIOS,
    Box,
    ObstacleField,
    SyntheticCurrent,
    UniformCurrent,
    generate_episode,
    get_scenario,
    make_current,
)


def test_box():
    b = Box()
    assert b.contains(np.array([0.0, 0.0, 10.0])) and not b.contains(np.array([0.0, 0.0, 0.0]))
    with pytest.raises(ValueError):
        Box(x=(1.0, -1.0))


def _synthetic(n=500, seed=0):
    c = SyntheticCurrent(n)
    b = Box()
    for i in range(n):
        c.reset(i, np.random.default_rng(seed + i), b)
    return c, b


def test_synthetic_current_has_realistic_speeds_and_is_seeded():
    c, b = _synthetic()
    pos = np.random.default_rng(1).uniform(b.lo, b.hi, (500, 3))
    v, ok = c.sample(pos, np.zeros(500))
    sp = np.linalg.norm(v, axis=1)
    assert ok.all()
    assert 0.05 < np.median(sp) < 0.35 and np.percentile(sp, 95) < 0.5 and sp.max() < 0.8
    c2, _ = _synthetic()
    assert np.array_equal(c2.sample(pos, np.zeros(500))[0], v)


def test_gauss_markov_statistics():
    c, _ = _synthetic(2000)
    sig = np.asarray(c.cfg.gm_sigma)
    assert np.allclose(c.gm.std(axis=0), sig, rtol=0.1)  # starts stationary
    before = c.gm.copy()
    c.advance(1.0)
    a = math.exp(-1.0 / c.cfg.gm_tau)
    corr = np.corrcoef(before[:, 0], c.gm[:, 0])[0, 1]
    assert corr == pytest.approx(a, abs=0.02)
    for _ in range(300):
        c.advance(1.0)
    assert np.allclose(c.gm.std(axis=0), sig, rtol=0.1)  # stays stationary


def test_vortex_is_azimuthal_and_finite_at_its_centre():
    c = SyntheticCurrent(1)
    c.reset(0, np.random.default_rng(0), Box())
    c.drift[:] = c.tide[:] = c.gm[:] = 0.0
    centre = np.array([[*c.centre[0], 5.0]])
    v, _ = c.sample(centre, np.zeros(1))
    assert np.all(np.isfinite(v)) and np.linalg.norm(v) < 1e-9
    p = centre + [[20.0, 0.0, 0.0]]
    v, _ = c.sample(p, np.zeros(1))
    assert abs(v[0, 0]) < 1e-12 and abs(v[0, 1]) > 0.01  # perpendicular to the radius


def test_uniform_and_unknown_current():
    u = UniformCurrent(3, (0.1, 0.2, 0.0))
    v, ok = u.sample(np.zeros((3, 3)), np.zeros(3))
    assert np.allclose(v, [[0.1, 0.2, 0.0]] * 3) and ok.all()
    with pytest.raises(ValueError, match="unknown current"):
        make_current("gulfstream", 1)


def test_obstacles_stay_in_the_workspace_and_keep_their_speed():
    sc = get_scenario("high-speed")
    n = 32
    f = ObstacleField(n, sc.k_max, sc.box)
    for i in range(n):
        ep = generate_episode(sc, i)
        o = sc.obstacles
        f.set_env(
            i,
            ep.obs_pos,
            ep.obs_radius,
            ep.obs_speed,
            ep.obs_heading,
            ep.obs_elev,
            o.heading_sigma,
            o.elev_sigma,
            o.elev_max,
            ep.obstacle_key,
        )
    for _ in range(3000):
        f.step(0.1)
        lo = sc.box.lo + f.radius[..., None] - 1e-9
        hi = sc.box.hi - f.radius[..., None] + 1e-9
        assert np.all((f.pos >= lo) | ~f.active[..., None]) and np.all(
            (f.pos <= hi) | ~f.active[..., None]
        )
    sp = np.linalg.norm(f.vel, axis=-1)
    assert np.allclose(sp[f.active], f.speed[f.active])


def test_static_obstacles_do_not_move():
    sc = get_scenario("static")
    f = ObstacleField(1, sc.k_max, sc.box)
    ep = generate_episode(sc, 3)
    f.set_env(
        0,
        ep.obs_pos,
        ep.obs_radius,
        ep.obs_speed,
        ep.obs_heading,
        ep.obs_elev,
        0,
        0,
        0,
        ep.obstacle_key,
    )
    p0 = f.pos.copy()
    for _ in range(100):
        f.step(0.1)
    assert np.array_equal(f.pos, p0)


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_scenario_sampling_properties(name):
    sc = get_scenario(name)
    near_path = 0
    n = 1500
    for s in range(n):
        ep = generate_episode(sc, s)
        length = np.linalg.norm(ep.goal - ep.start)
        assert sc.start_goal_distance[0] - 1e-9 <= length <= sc.start_goal_distance[1] + 1e-9
        assert sc.box.contains(ep.start) and sc.box.contains(ep.goal)
        m = len(ep.obs_radius)
        assert 1 <= m <= sc.k_max
        for p, r in zip(ep.obs_pos, ep.obs_radius, strict=True):
            for q in (ep.start, ep.goal):
                assert np.linalg.norm(p - q) - r - sc.auv_radius >= sc.clearance_start_goal - 1e-9
        d = np.linalg.norm(ep.obs_pos[:, None] - ep.obs_pos[None], axis=-1)
        rr = ep.obs_radius[:, None] + ep.obs_radius[None]
        assert np.all((d >= rr) | np.eye(m, dtype=bool))
        if sc.obstacles.speed[1] == 0:
            u = (ep.goal - ep.start) / length
            rel = ep.obs_pos - ep.start
            along = rel @ u
            perp = np.linalg.norm(rel - np.outer(along, u), axis=1)
            near_path += np.any(
                (perp < ep.obs_radius + sc.auv_radius + 1.0) & (along > 0) & (along < length)
            )
    if sc.obstacles.speed[1] == 0:
        assert near_path / n > 0.9  # avoidance is necessary in most episodes


def test_high_speed_obstacles_intercept_the_path():
    sc = get_scenario("high-speed")
    hits = 0
    n = 300
    for s in range(n):
        ep = generate_episode(sc, s)
        u = (ep.goal - ep.start) / np.linalg.norm(ep.goal - ep.start)
        t_auv = np.linspace(0, 60, 601)
        auv = ep.start + np.outer(t_auv * sc.nominal_speed, u)
        v = ep.obs_speed[:, None] * np.stack(
            [
                np.cos(ep.obs_elev) * np.cos(ep.obs_heading),
                np.cos(ep.obs_elev) * np.sin(ep.obs_heading),
                np.sin(ep.obs_elev),
            ],
            axis=1,
        )
        obs = ep.obs_pos[:, None, :] + v[:, None, :] * t_auv[None, :, None]
        gap = np.linalg.norm(obs - auv[None], axis=-1) - ep.obs_radius[:, None] - sc.auv_radius
        hits += np.any(gap.min(axis=1) < 0)
    assert hits / n > 0.5  # a straight-line AUV at nominal speed would be hit (62 % here)


def test_episode_is_a_function_of_the_seed():
    sc = get_scenario("low-speed")
    a, b = generate_episode(sc, 11), generate_episode(sc, 11)
    assert np.array_equal(a.obs_pos, b.obs_pos) and np.array_equal(a.goal, b.goal)
    assert not np.array_equal(generate_episode(sc, 12).goal, a.goal)


def test_unknown_scenario():
    with pytest.raises(ValueError, match="unknown scenario"):
        get_scenario("turbulent")
