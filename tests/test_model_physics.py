"""The model against known REMUS 100 behaviour (Prestero 2001 and an independent
re-implementation of his equations): magnitudes within 10 %."""

import math

import numpy as np
import pytest

from auvctl.model import AUVModel, initial_state, remus100_parameters
from auvctl.model.remus100 import mass_matrices
from auvctl.sim import Simulator
from auvctl.sim.manoeuvres import turning_circle


@pytest.mark.parametrize(("rudder", "rate", "diameter"), [(4.0, 9.0, 17.5), (10.0, 11.2, None)])
def test_turning_circle(neutral_model, rudder, rate, diameter):
    tc = turning_circle(neutral_model, rudder)
    assert tc.yaw_rate_deg_s < 0  # positive rudder turns to port
    assert abs(tc.yaw_rate_deg_s) == pytest.approx(rate, rel=0.10)
    if diameter is not None:
        assert tc.diameter_m == pytest.approx(diameter, rel=0.10)
    assert -7.7 <= tc.roll_deg <= -4.5


def test_stern_plane_sign_positive_pitches_nose_down(neutral_model):
    sim = Simulator(neutral_model)
    u = np.array([3.86, 0.0, math.radians(5)])
    sim.reset(initial_state(u0=1.54), u0=u)
    for _ in range(10):
        x, _ = sim.step(u)
    assert x[0, 10] < 0 and x[0, 4] < 0  # q < 0, theta < 0


def test_open_loop_pitch_is_unstable_at_cruise(neutral_model):
    sim = Simulator(neutral_model)
    x0 = initial_state(u0=1.54)
    x0[4] = math.radians(2.0)
    sim.reset(x0)
    th = []
    for _ in range(600):
        x, _ = sim.step(np.array([3.86, 0.0, 0.0]))
        th.append(x[0, 4])
    assert np.max(np.abs(th)) > math.radians(5.0)  # the 2 deg disturbance grows


def test_energy_decays_without_thrust_when_neutral(neutral_model):
    P = neutral_model.params
    MRB, MA = mass_matrices(P)
    Mt = MRB + MA
    assert np.allclose(Mt, Mt.T)
    sim = Simulator(neutral_model)
    x0 = initial_state(u0=1.5)
    x0[3:5] = (0.3, 0.2)
    x0[7:12] = (0.2, -0.1, 0.3, 0.1, -0.2)
    sim.reset(x0)
    energy = []
    for _ in range(300):
        x = sim.x[0]
        nu = x[6:12]
        pot = P["W"] * P["z_G"] * (1 - math.cos(x[3]) * math.cos(x[4]))
        energy.append(0.5 * nu @ Mt @ nu + pot)
        sim.step(np.zeros(3))
    energy = np.array(energy)
    assert np.all(np.diff(energy) <= 1e-9)
    assert energy[-1] < 0.1 * energy[0]


def test_neutral_vehicle_at_rest_stays_at_rest(neutral_model):
    sim = Simulator(neutral_model)
    sim.reset(initial_state(z=5.0))
    for _ in range(100):
        x, _ = sim.step(np.zeros(3))
    assert np.allclose(x[0], initial_state(z=5.0), atol=1e-12)


def test_positive_buoyancy_rises():
    sim = Simulator(AUVModel())  # B = 306 > W = 299
    sim.reset(initial_state(z=5.0))
    for _ in range(100):
        x, _ = sim.step(np.zeros(3))
    assert x[0, 2] < 5.0 - 0.1 and x[0, 8] < 0


def test_vehicle_drifts_with_a_uniform_current(neutral_model):
    """At rest relative to the water, no hydrodynamic force acts: it moves with the current."""
    vc = np.array([0.3, -0.2, 0.0])
    psi = 0.7
    x0 = initial_state(psi=psi)
    R = np.array([[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]])
    x0[6:9] = R.T @ vc
    sim = Simulator(neutral_model)
    sim.reset(x0)
    for _ in range(200):
        x, _ = sim.step(np.zeros(3), vc)
    assert np.allclose(x[0, 0:3], vc * 20.0, atol=1e-9)
    assert np.allclose(x[0, 6:12], x0[6:12], atol=1e-12)


def test_current_changes_ground_speed_not_water_speed(neutral_model):
    sim = Simulator(neutral_model, n=2)
    sim.reset(np.array([initial_state(u0=1.54), initial_state(u0=1.94)]))
    vc = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0]])
    u = np.array([[3.86, 0.0, 0.0]] * 2)
    for _ in range(50):
        x, _ = sim.step(u, vc)
    # following current: same speed through the water, 0.4 m/s more over ground
    assert x[1, 6] - x[0, 6] == pytest.approx(0.4, abs=0.01)
    assert x[1, 0] - x[0, 0] == pytest.approx(0.4 * 5.0, abs=0.05)


def test_actuator_saturation_and_rate_limit(model):
    dmax = model.params["delta_max"]
    rate = model.params["delta_rate_max"]
    u = np.asarray(model.actuate([100.0, 1.0, -1.0], [0.0, 0.0, 0.0], 0.1)).ravel()
    assert u[0] == pytest.approx(model.params["thrust_max"])
    assert u[1] == pytest.approx(rate * 0.1) and u[2] == pytest.approx(-rate * 0.1)
    u = np.asarray(model.actuate([-5.0, 1.0, -1.0], [0.0, dmax, -dmax], 0.1)).ravel()
    assert u[0] == pytest.approx(model.params["thrust_min"])
    assert u[1] == pytest.approx(dmax) and u[2] == pytest.approx(-dmax)


def test_rate_limit_can_be_disabled():
    m = AUVModel(remus100_parameters(delta_rate_max=0.0))
    u = np.asarray(m.actuate([1.0, 1.0, -1.0], [0.0, 0.0, 0.0], 0.1)).ravel()
    assert u[1] == pytest.approx(m.params["delta_max"])


def test_jacobians_match_finite_differences(model):
    rng = np.random.default_rng(1)
    x = initial_state(u0=1.4) + rng.normal(0, 0.05, 12)
    u = np.array([4.0, 0.05, -0.03])
    vc = np.array([0.2, -0.1, 0.02])
    _f0, A, B = (np.asarray(a) for a in model.step_jac(x, u, vc, 0.1))
    eps = 1e-6
    A_fd = np.column_stack(
        [
            (
                np.asarray(model.step(x + eps * e, u, vc, 0.1))
                - np.asarray(model.step(x - eps * e, u, vc, 0.1))
            ).ravel()
            / (2 * eps)
            for e in np.eye(12)
        ]
    )
    B_fd = np.column_stack(
        [
            (
                np.asarray(model.step(x, u + eps * e, vc, 0.1))
                - np.asarray(model.step(x, u - eps * e, vc, 0.1))
            ).ravel()
            / (2 * eps)
            for e in np.eye(3)
        ]
    )
    assert np.allclose(A, A_fd, atol=1e-6) and np.allclose(B, B_fd, atol=1e-6)
    Ac, Bc = (np.asarray(a) for a in model.f_jac(x, u, vc))
    assert Ac.shape == (12, 12) and Bc.shape == (12, 3)


def test_rk4_substeps_converge():
    P = remus100_parameters(B=299.0)
    x0 = initial_state(u0=1.5)
    out = {}
    for ns in (2, 16):
        m = AUVModel(P, n_substeps=ns)
        x = x0.copy()
        for k in range(100):
            u = [5.0, 0.2 * math.sin(0.05 * k), 0.1 * math.cos(0.03 * k)]
            x = np.asarray(m.step(x, u, [0.3, -0.2, 0.05], 0.1)).ravel()
        out[ns] = x
    assert np.abs(out[2] - out[16]).max() < 1e-3


def test_the_fitted_diameter_is_the_circle_through_the_track():
    import numpy as np

    from auvctl.sim.manoeuvres import fit_circle

    a = np.linspace(0.0, 1.5 * np.pi, 200)
    assert fit_circle(3.0 + 8.5 * np.cos(a), -2.0 + 8.5 * np.sin(a)) == pytest.approx(8.5)
    assert fit_circle(np.arange(10.0), np.zeros(10)) == float("inf")  # a straight track
