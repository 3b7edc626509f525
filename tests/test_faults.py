"""Actuator faults (auvctl.world.faults): each does what it says, seeded per episode."""

import math

import numpy as np
import pytest

from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.world.faults import ActuatorFaults
from auvctl.world.scenarios import get_scenario


def _core(n=2, seeds=(3, 4), **faults):
    sc = get_scenario("static").with_overrides(faults=faults)
    core = AUVAvoidCore(make_config(sc), n=n)
    for i, s in enumerate(seeds):
        core.reset_env(i, s)
    core.refresh()
    return core


def _fly(core, action, steps):
    applied = []
    for _ in range(steps):
        core.step(np.tile(action, (core.n, 1)))
        applied.append(core.sim.u.copy())
    return np.array(applied)  # (T, N, 3)


def test_no_faults_by_default():
    assert not get_scenario("static").faults.active
    core = _core()
    assert core.actuators.STATE == () and "actuators.thrust" not in core.snapshot()


def test_thrust_loss_scales_the_thrust_per_episode():
    core = _core(thrust_scale=(0.4, 0.7))
    u = _fly(core, [1.0, 0.0, 0.0], 3)[-1]
    tmax = core.u_hi[0]
    share = u[:, 0] / tmax
    assert np.all((share >= 0.4) & (share <= 0.7)) and share[0] != share[1]
    again = _core(thrust_scale=(0.4, 0.7))
    assert np.array_equal(_fly(again, [1.0, 0.0, 0.0], 3)[-1], u)  # same seeds, same draws


def test_slow_fins_slew_at_the_reduced_rate():
    core = _core(fin_rate_scale=0.25)
    u = _fly(core, [0.5, 1.0, -1.0], 10)
    rate = core.model.params["delta_rate_max"] * 0.25 * core.config.scenario.dt
    steps = np.abs(np.diff(u[:, 0, 1:], axis=0))
    assert steps.max() == pytest.approx(rate, rel=1e-9)


def test_delay_holds_commands_back():
    core = _core(delay=0.3)
    u = _fly(core, [0.5, 1.0, 0.0], 6)
    assert np.all(u[:3, :, 1] == 0.0)  # three 0.1 s steps late
    assert np.all(u[3, :, 1] > 0.0)


def test_a_stuck_fin_stays_where_it_was():
    core = _core(n=4, seeds=(1, 2, 3, 4), stuck_fin=True, stuck_onset=(1.0, 2.0))
    u = _fly(core, [0.5, 0.0, 0.0], 30)
    core_axis = core.actuators.stuck_axis.copy()
    assert set(core_axis) <= {1, 2} and len(set(core_axis)) == 2  # both fins occur
    u2 = np.concatenate([u, _fly(core, [0.5, 1.0, 1.0], 30)])  # now command hard over
    for i, a in enumerate(core_axis):
        assert np.all(u2[-10:, i, a] == u2[25, i, a])  # frozen
        assert abs(u2[-1, i, 3 - a]) > math.radians(10)  # the other fin still moves


def test_fault_state_survives_a_snapshot():
    a = _core(delay=0.2, thrust_scale=(0.5, 0.6), stuck_fin=True, stuck_onset=(0.5, 0.5))
    _fly(a, [0.3, 0.5, -0.5], 8)
    b = _core(
        seeds=(9, 10), delay=0.2, thrust_scale=(0.5, 0.6), stuck_fin=True, stuck_onset=(0.5, 0.5)
    )
    b.restore(a.snapshot())
    assert np.array_equal(_fly(a, [0.8, -0.5, 0.5], 8), _fly(b, [0.8, -0.5, 0.5], 8))


def test_bad_faults_are_refused():
    with pytest.raises(ValueError, match="fin_rate_scale"):
        ActuatorFaults(fin_rate_scale=0.0)
    with pytest.raises(ValueError, match="thrust_scale"):
        ActuatorFaults(thrust_scale=(0.8, 0.5))
    with pytest.raises(ValueError, match="delay"):
        ActuatorFaults(delay=-1.0)


def test_thrust_loss_is_not_reported_to_controllers():
    core = _core(thrust_scale=(0.5, 0.5))
    _fly(core, [1.0, 0.0, 0.0], 3)
    info = core.info(0)
    assert info["applied_input"][0] == pytest.approx(core.u_hi[0])  # what it asked for
    assert info["truth"]["applied_input"][0] == pytest.approx(0.5 * core.u_hi[0])
