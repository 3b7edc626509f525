"""The Riccati solvers of auvctl.control.lqr against python-control's LAPACK-based ones."""

import control
import numpy as np
import pytest

from auvctl.control.autopilot import Autopilot
from auvctl.control.lqr import care, care_gain, dare, dare_gain


def _random_system(rng, n, m, discrete):
    a = rng.normal(size=(n, n)) * (0.4 if discrete else 1.0)
    b = rng.normal(size=(n, m))
    q = np.diag(rng.uniform(0.1, 3.0, n))
    r = np.diag(rng.uniform(0.1, 3.0, m))
    return a, b, q, r


@pytest.mark.parametrize("seed", range(6))
def test_care_gain_equals_python_control(seed):
    rng = np.random.default_rng(seed)
    a, b, q, r = _random_system(rng, 2 + seed, 1 + seed % 3, discrete=False)
    k_ref, x_ref, _ = control.lqr(a, b, q, r)
    np.testing.assert_allclose(care_gain(a, b, q, r), k_ref, rtol=1e-9, atol=1e-10)
    x = care(a, b, q, r)
    resid = a.T @ x + x @ a - x @ b @ np.linalg.solve(r, b.T) @ x + q
    assert np.abs(resid).max() <= 1e-9 * max(1.0, np.abs(x).max())
    np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-10)


@pytest.mark.parametrize("seed", range(6))
def test_dare_gain_equals_python_control(seed):
    rng = np.random.default_rng(100 + seed)
    a, b, q, r = _random_system(rng, 2 + seed, 1 + seed % 3, discrete=True)
    k_ref, x_ref, _ = control.dlqr(a, b, q, r)
    np.testing.assert_allclose(dare_gain(a, b, q, r), k_ref, rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(dare(a, b, q, r), x_ref, rtol=1e-9, atol=1e-10)


def test_autopilot_and_rmpc_gains_equal_python_control(model):
    from auvctl.baselines.rmpc.controller import RMPCController
    from auvctl.control.autopilot import LAT_IDX, AutopilotWeights

    ap = Autopilot(model)
    w = AutopilotWeights()
    # the same subsystem the autopilot designs on, solved by python-control
    x0 = np.zeros(12)
    x0[2], x0[6] = 20.0, w.cruise_speed
    u = np.array([model.trim_thrust(w.cruise_speed), 0.0, 0.0])
    A, B = (np.asarray(m) for m in model.f_jac(x0, u, np.zeros(3)))
    li = list(LAT_IDX)
    a_lat = np.zeros((6, 6))
    a_lat[:5, :5] = A[np.ix_(li, li)]
    a_lat[5, 4] = 1.0
    b_lat = np.zeros((6, 1))
    b_lat[:5, 0] = B[li, 1]
    k_ref, _, _ = control.lqr(a_lat, b_lat, np.diag(w.q_lat), [[w.r_lat]])
    np.testing.assert_allclose(ap.k_lat, np.ravel(k_ref), rtol=1e-9)
    rmpc = RMPCController()
    assert rmpc.K.shape == (3, 12) and np.all(np.isfinite(rmpc.K))


def test_an_unstabilisable_system_is_an_error():
    a = np.array([[1.0, 0.0], [0.0, 2.0]])  # the unstable mode 2 is not reached by b
    b = np.array([[1.0], [0.0]])
    with pytest.raises(ArithmeticError):
        care_gain(a, b, np.eye(2), np.eye(1))
