"""The hard tier: a gate across the path, pursuers, dense fields (docs/scenarios.md)."""

import numpy as np

from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.evaluation.conditions import combine
from auvctl.world.scenarios import generate_episode, get_scenario


def _line_distance(p, a, b):
    u = (b - a) / np.linalg.norm(b - a)
    d = p - a
    return np.linalg.norm(d - u * (d @ u))


def test_the_gate_straddles_the_path_with_the_gap_asked_for():
    sc = get_scenario("static").with_overrides(obstacles={"gate_gap": 3.0})
    assert sc.slots == 10  # 6-8 obstacles and the gate's two spheres
    for seed in range(20):
        ep = generate_episode(sc, seed)
        (p1, p2), (r1, r2) = ep.obs_pos[:2], ep.obs_radius[:2]
        assert r1 == r2 and 5.0 <= r1 <= 7.0 and ep.obs_speed[:2].tolist() == [0.0, 0.0]
        assert (
            np.linalg.norm(p1 - p2) - r1 - r2 == np.float64(3.0)
            or abs(np.linalg.norm(p1 - p2) - r1 - r2 - 3.0) < 1e-9
        )
        mid = 0.5 * (p1 + p2)
        assert _line_distance(mid, ep.start, ep.goal) < 1e-9  # the line through the gap
        for p, r in zip(ep.obs_pos[2:], ep.obs_radius[2:], strict=True):  # no overlaps
            assert min(np.linalg.norm(p - p1) - r - r1, np.linalg.norm(p - p2) - r - r2) >= 1.0


def test_the_nominal_worlds_do_not_change():
    for name in ("static", "high-speed"):
        sc = get_scenario(name)
        a = generate_episode(sc, 7)
        assert a.obs_pursue is None
        hard = generate_episode(sc.with_overrides(obstacles={"pursuit_fraction": 0.5}), 7)
        assert np.array_equal(a.obs_pos, hard.obs_pos)  # pursuers drawn from their own stream


def _closest(pursuit_fraction, steps=1500):
    sc = get_scenario("high-speed").with_overrides(
        obstacles={"pursuit_fraction": pursuit_fraction, "pursuit_range": 200.0}
    )
    core = AUVAvoidCore(make_config(sc), n=1)
    core.reset_env(0, 11)
    core.refresh()
    ob = core.obstacles
    m = int(ob.count[0])
    d = []
    for _ in range(steps):
        ob.step(0.1, core.sim.x[:, :3])  # the vehicle stays where it is
        d.append(np.linalg.norm(ob.pos[0, :m] - core.sim.x[0, :3], axis=1))
    return np.array(d), ob.pursue[0, :m].copy()


def test_pursuers_close_in_and_the_others_walk_as_before():
    free, _ = _closest(0.0)
    hunt, who = _closest(1.0)
    assert who.all()  # every moving obstacle of the high-speed scenario pursues
    # they come much closer than the random walkers (they overshoot and circle back:
    # 0.1 rad/s at ~1 m/s is a 10 m turning radius)
    assert np.median(hunt.min(axis=0)) < 0.5 * np.median(free.min(axis=0))
    assert hunt.min() < 3.0  # someone reaches the (motionless) vehicle


def test_pursuit_state_is_in_the_snapshot_only_with_pursuers():
    sc = get_scenario("high-speed")
    assert "obstacles.pursue" not in AUVAvoidCore(make_config(sc), n=1).snapshot()
    hard = sc.with_overrides(obstacles={"pursuit_fraction": 0.5})
    assert "obstacles.pursue" in AUVAvoidCore(make_config(hard), n=1).snapshot()


def test_hard_conditions_combine_and_size_their_slots():
    name, over = combine("dense,narrow-passage,pursuers")
    sc = get_scenario("high-speed").with_overrides(**over)
    assert name == "pursuers,narrow-passage,dense" and sc.slots == 18
    core = AUVAvoidCore(make_config(sc), n=1)
    core.reset_env(0, 3)
    core.refresh()
    assert int(core.obstacles.count[0]) >= 16


def test_bad_hard_tier_settings_are_refused():
    import pytest

    base = get_scenario("static")
    for bad, why in (
        ({"gate_gap": -1.0}, "gate_gap"),
        ({"gate_gap": float("nan")}, "finite"),
        ({"pursuit_fraction": 5.0}, "pursuit_fraction"),
        ({"pursuit_turn_rate": -1.0}, "pursuit_turn_rate"),
        ({"gate_radius": (-3.0, -2.0)}, "gate_radius"),
        ({"gate_at": (0.0, 0.5)}, "gate_at"),
    ):
        with pytest.raises(ValueError, match=why):
            base.with_overrides(obstacles=bad)
    from auvctl.world.geometry import Box

    tight = base.with_overrides(
        box=Box(z=(2.0, 14.0)), depth=(5.0, 11.0), max_depth_change=1.0,
        obstacles={"gate_gap": 3.0, "gate_radius": (20.0, 20.0)},
    )  # fmt: skip
    with pytest.raises(ValueError, match="no room for the gate"):
        generate_episode(tight, 0)
