"""Model mismatch (auvctl.model.mismatch): the perturbed plant, per episode, seeded."""

import numpy as np
import pytest

from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.model import AUVModel, initial_state
from auvctl.model import mismatch as mm
from auvctl.world.plant import PlantMismatch
from auvctl.world.scenarios import get_scenario


@pytest.fixture(scope="module")
def model():
    return AUVModel()


def test_the_nominal_plant_vector_is_the_nominal_model(model):
    x0 = initial_state(0, 0, 20, psi=0.3, u0=1.5)
    u, up, vc = np.array([4.0, 0.1, -0.05]), np.zeros(3), np.array([0.2, -0.1, 0.01])
    a = np.array(model.sim_step(x0, u, up, vc, 0.1)[0])
    theta = mm.plant_vector(model.params, {})
    b = np.array(model.plant_sim_step(x0, u, up, np.r_[vc, theta], 0.1)[0])
    assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_the_inverse_is_an_inverse():
    a = np.random.default_rng(0).normal(size=(6, 6)) + 6 * np.eye(6)
    from auvctl.numerics import identity, solve

    inv = np.array(solve(a.tolist(), identity(6))[0])
    assert np.allclose(inv @ a, np.eye(6), atol=1e-12)
    with pytest.raises(ArithmeticError, match="singular"):
        solve([[1.0, 2.0], [2.0, 4.0]], identity(2))


def test_draws_stay_within_the_level(model):
    rng = np.random.default_rng(1)
    for _ in range(50):
        th = mm.draw_plant(model.params, 0.2, rng)
        k = th[[mm.K_ADDED, mm.K_DAMP, mm.K_LIFT, mm.K_FIN, mm.K_MASS]]
        assert np.all((k >= 0.8) & (k <= 1.2))
        assert abs(th[mm.D_BUOYANCY]) <= 0.2 * (model.params["B"] - model.params["W"])
        assert abs(th[mm.D_ZG]) <= 0.2 * model.params["z_G"]


def _core(level, seeds=(5, 6, 5)):
    sc = get_scenario("static").with_overrides(mismatch={"level": level})
    core = AUVAvoidCore(make_config(sc), n=len(seeds))
    for i, s in enumerate(seeds):
        core.reset_env(i, s)
    core.refresh()
    return core


def test_each_episode_flies_its_own_plant():
    assert _core(0.0).sim.plant is None  # no mismatch: the nominal compiled step
    core = _core(0.3)
    p = core.sim.plant
    assert np.array_equal(p[0], p[2]) and not np.array_equal(p[0], p[1])  # seeded per episode
    nominal = _core(0.0, seeds=(5,))
    for _ in range(100):
        core.step(np.tile([0.6, 0.3, 0.0], (3, 1)))
        nominal.step(np.array([[0.6, 0.3, 0.0]]))
    assert np.array_equal(core.sim.x[0], core.sim.x[2])
    assert np.abs(core.sim.x[0, 6:12] - nominal.sim.x[0, 6:12]).max() > 1e-3  # another vehicle


def test_the_plant_survives_a_snapshot():
    a = _core(0.3)
    a.step(np.zeros((3, 3)))
    snap = a.snapshot()
    assert "sim.plant" in snap
    b = _core(0.3, seeds=(1, 2, 3))
    b.restore(snap)
    assert np.array_equal(b.sim.plant, a.sim.plant)
    with pytest.raises(ValueError, match=r"sim\.plant"):
        b.restore({k: v for k, v in snap.items() if k != "sim.plant"})


def test_bad_levels_are_refused():
    with pytest.raises(ValueError, match=r"between 0 and 0\.9"):
        PlantMismatch(level=1.5)
