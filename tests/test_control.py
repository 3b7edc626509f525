import math

import numpy as np
import pytest

from auvctl.baselines.apf import APFConfig, make_controller, potential_direction
from auvctl.control import input_to_action
from auvctl.control.autopilot import LAT_IDX, LON_IDX, Autopilot
from auvctl.model import AUVModel, initial_state
from auvctl.sim import Simulator


def test_autopilot_gains_stabilise_the_linearised_loops():
    m = AUVModel()
    ap = Autopilot(m)
    x0 = initial_state(z=20.0, u0=1.5)
    A, B = (np.asarray(a) for a in m.f_jac(x0, [m.trim_thrust(1.5), 0, 0], np.zeros(3)))
    li, lo = list(LAT_IDX), list(LON_IDX)
    a_lat = np.zeros((6, 6))
    a_lat[:5, :5] = A[np.ix_(li, li)]
    a_lat[5, 4] = 1
    b_lat = np.zeros((6, 1))
    b_lat[:5, 0] = B[li, 1]
    a_lon = np.zeros((5, 5))
    a_lon[:4, :4] = A[np.ix_(lo, lo)]
    a_lon[4, 3] = 1
    b_lon = np.zeros((5, 1))
    b_lon[:4, 0] = B[lo, 2]
    # the open-loop vertical plane is unstable (Munk moment); the loops are not
    assert np.max(np.linalg.eigvals(A[np.ix_(lo[:3], lo[:3])]).real) > 0
    assert np.max(np.linalg.eigvals(a_lat - b_lat @ ap.k_lat[None]).real) < 0
    assert np.max(np.linalg.eigvals(a_lon - b_lon @ ap.k_lon[None]).real) < 0


def test_autopilot_tracks_heading_depth_and_speed_in_a_current():
    m = AUVModel()  # positively buoyant: the depth integrator must hold depth
    ap = Autopilot(m)
    sim = Simulator(m)
    sim.reset(initial_state(z=20.0, u0=1.2))
    vc = np.array([0.2, 0.1, 0.0])
    for _ in range(600):
        u = ap.command(sim.x[0], math.radians(90), 0.0, 1.5, 0.1, vc)
        sim.step(u, vc)
    x = sim.x[0]
    assert abs(math.degrees(x[5]) - 90) < 3
    assert abs(x[2] - 20.0) < 0.5
    assert sim.status[0] == 0


def test_input_to_action_inverts_the_env_mapping():
    m = AUVModel()
    u = np.array([4.5, 0.1, -0.2])
    a = input_to_action(u, m.u_min, m.u_max)
    back = m.u_min + (a + 1) / 2 * (m.u_max - m.u_min)
    assert np.allclose(back, u)


def test_potential_turns_away_from_an_obstacle_ahead():
    cfg = APFConfig()
    pos, goal = np.zeros(3), np.array([50.0, 0.0, 0.0])
    free = potential_direction(
        pos,
        np.array([1.5, 0, 0]),
        goal,
        np.zeros((0, 3)),
        np.zeros((0, 3)),
        np.zeros(0),
        (-100, 100),
        cfg,
    )
    assert np.allclose(free, [1, 0, 0])
    obs = np.array([[6.0, 0.5, 0.0]])
    d = potential_direction(
        pos, np.array([1.5, 0, 0]), goal, obs, np.zeros((1, 3)), np.array([3.0]), (-100, 100), cfg
    )
    assert d[1] < -0.2  # steers to the side away from the obstacle (it sits to starboard)


@pytest.mark.parametrize("scenario", ["static", "high-speed"])
def test_apf_reaches_goals_without_collisions(scenario):
    from auvctl.env.gym_env import AUVAvoidEnv

    env = AUVAvoidEnv(scenario=scenario)
    c = make_controller()
    outcomes = []
    for s in range(4):
        obs, info = env.reset(seed=500 + s)
        c.reset(s, {**info, "config": env.config})
        while True:
            obs, _, te, tr, info = env.step(c.act(obs, info))
            if te or tr:
                break
        outcomes.append(info["outcome"])
    assert "collision" not in outcomes and outcomes.count("success") >= 3


def test_compiled_autopilot_equals_the_numpy_reference():
    """The same arithmetic in two forms; sums may round differently (another order, or
    fused multiply-adds on another CPU), so they agree to 1e-12 relative, not bit for bit."""
    a, b = Autopilot(), Autopilot()
    rng = np.random.default_rng(4)
    for k in range(200):
        x = rng.normal(size=12) * 0.5
        x[2], x[6] = 20.0 + rng.normal(), 1.5 + x[6]
        vc = None if k % 3 == 0 else rng.normal(size=3) * 0.3
        args = (x, rng.uniform(-3, 3), rng.uniform(-0.3, 0.3), rng.uniform(1, 2), 0.1, vc)
        np.testing.assert_allclose(a.command(*args), b.command_reference(*args), rtol=1e-12,
                                   atol=1e-12)  # fmt: skip
        np.testing.assert_allclose(
            (a.z_ref, a.z_int, a.psi_int), (b.z_ref, b.z_int, b.psi_int), rtol=1e-12, atol=1e-12
        )
    a.reset()
    assert a.z_ref is None and a.z_int == 0.0


def test_compiled_field_matches_potential_direction():
    from auvctl.baselines.apf.controller import field_direction, field_params, ground_velocity

    cfg = APFConfig()
    rng = np.random.default_rng(5)
    for _ in range(300):
        x = rng.normal(size=12) * 0.5
        x[:3] = rng.uniform(0, 40, 3)
        m = int(rng.integers(0, 6))
        pos, vel, rad = rng.uniform(0, 40, (m, 3)), rng.normal(size=(m, 3)), rng.uniform(1, 4, m)
        goal = rng.uniform(0, 60, 3)
        clear = np.linalg.norm(pos - x[:3], axis=1) - rad - 0.8
        seen = clear <= 20.0
        ref = potential_direction(
            x[:3], ground_velocity(x), goal, pos[seen], vel[seen], clear[seen], (2.0, 50.0), cfg
        )
        got = field_direction(
            x, goal, pos, vel, rad, 20.0, 0.8, 2.0, 50.0, field_params(cfg), np.empty(3)
        )
        assert np.allclose(got, ref, atol=1e-12)
