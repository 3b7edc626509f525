import numpy as np
import pytest

from auvctl.baselines.rmpc import RMPCConfig, RMPCController
from auvctl.baselines.rmpc.qp import LTVQP, NU, NX, QPWeights
from auvctl.env.gym_env import AUVAvoidEnv


def _kkt_solution(qp: LTVQP) -> np.ndarray:
    """Independent solve of the equality-constrained QP (no inequality active)."""
    P = qp.P.toarray()
    P = P + np.triu(P, 1).T
    A = qp.A.toarray()
    eq = np.isclose(qp.l, qp.u)
    Ae, be = A[eq], qp.l[eq]
    n = P.shape[0]
    kkt = np.block([[P, Ae.T], [Ae, np.zeros((Ae.shape[0], Ae.shape[0]))]])
    rhs = np.r_[-qp.q, be]
    return np.linalg.lstsq(kkt, rhs, rcond=None)[0][:n]


def test_qp_matches_an_independent_solve():
    rng = np.random.default_rng(0)
    n, m = 4, 1
    qp = LTVQP(n, m, QPWeights(slack_l1=0.0), np.array([3.0, 0.0, 0.0]))
    qp.solver.update_settings(eps_abs=1e-9, eps_rel=1e-9, max_iter=100000)
    A = np.eye(NX)[None].repeat(n, 0) + 0.05 * rng.normal(size=(n, NX, NX))
    B = 0.1 * rng.normal(size=(n, NX, NU))
    c = 0.1 * rng.normal(size=(n, NX))
    x0 = rng.normal(size=NX) * 0.1
    ref = rng.normal(size=(n + 1, NX)) * 0.1
    big = np.full(3, 1e6)
    qp.update(
        x0,
        A,
        B,
        c,
        ref,
        np.zeros(3),
        -big,
        big,
        big,
        np.zeros((n, m, 3)),
        np.full((n, m), -np.inf),
        np.full(n, -1e6),
        np.full(n, 1e6),
        np.full(7, -1e6),
        np.full(7, 1e6),
    )
    ok, X, U, _, _ = qp.solve()
    assert ok
    z = _kkt_solution(qp)
    assert np.allclose(X.ravel(), z[: (n + 1) * NX], atol=1e-5)
    assert np.allclose(U.ravel(), z[(n + 1) * NX : (n + 1) * NX + n * NU], atol=1e-5)
    # the dynamics hold exactly in the solution
    for k in range(n):
        assert np.allclose(X[k + 1], A[k] @ X[k] + B[k] @ U[k] + c[k], atol=1e-6)


def _run(ctrl, seed, steps=None, scenario="static"):
    env = AUVAvoidEnv(scenario=scenario)
    obs, info = env.reset(seed=seed)
    ctrl.reset(seed, {**info, "config": env.config})
    acts = []
    k = 0
    while True:
        a = ctrl.act(obs, info)
        acts.append(a)
        obs, _, term, trunc, info = env.step(a)
        k += 1
        if term or trunc or (steps and k >= steps):
            return np.array(acts), info, env


def test_nominal_plan_satisfies_its_constraints():
    ctrl = RMPCController()
    _run(ctrl, 31, steps=150, scenario="high-speed")
    c = ctrl.cfg
    X, U = ctrl.plan_x, ctrl.plan_u
    assert X is not None
    assert np.all(U >= ctrl.u_lo - 1e-3) and np.all(U <= ctrl.u_hi + 1e-3)
    assert np.all(np.abs(X[1:, 4]) <= c.theta_max + 1e-3)
    assert np.all(np.abs(X[1:, 7:9]) <= c.sway_max + 1e-3)
    assert np.all(np.abs(X[1:, 9:12]) <= c.rate_max + 1e-3)
    assert np.all(np.abs(np.diff(U[:, 1])) <= ctrl.du_max[1] + 1e-3)


def test_tube_radius_grows_and_is_capped():
    ctrl = RMPCController(RMPCConfig(tube_growth=0.1, tube_max=0.5))
    t = np.arange(1, ctrl.cfg.horizon + 1) * ctrl.cfg.dt_mpc
    assert np.allclose(ctrl.tube, np.minimum(0.1 * t, 0.5))
    assert np.all(np.diff(ctrl.tube) >= 0) and ctrl.tube[-1] == pytest.approx(0.5)


def test_fallbacks_are_counted_and_never_raise(monkeypatch):
    ctrl = RMPCController()
    calls = {"n": 0}
    real = ctrl.qp.solve

    def flaky():
        calls["n"] += 1
        ok, X, U, S, it = real()
        return (calls["n"] <= 3 and ok), X, U, S, it  # works three times, then fails

    monkeypatch.setattr(ctrl.qp, "solve", flaky)
    acts, _, _ = _run(ctrl, 4, steps=400)
    st = ctrl.episode_stats()
    assert np.all(np.isfinite(acts)) and np.all(np.abs(acts) <= 1)
    assert st["solve_failed"] > 0 and st["fallback_shifted"] > 0 and st["fallback_safe"] > 0


def test_deterministic_and_independent_of_earlier_episodes():
    a, *_ = _run(RMPCController(), 11, steps=120, scenario="high-speed")
    ctrl = RMPCController()
    _run(ctrl, 12, steps=200, scenario="high-speed")  # another episode first
    b, *_ = _run(ctrl, 11, steps=120, scenario="high-speed")
    assert np.array_equal(a, b)


def test_rmpc_avoids_in_a_few_static_episodes():
    ctrl = RMPCController()
    outcomes = [_run(ctrl, 40 + s)[1]["outcome"] for s in range(3)]
    assert outcomes.count("success") >= 2 and "collision" not in outcomes


def test_ancillary_gain_follows_the_scenario_step_and_the_config():
    from auvctl.env import make_config
    from auvctl.world.scenarios import get_scenario

    ctrl = RMPCController()
    k_default = ctrl.K.copy()
    coarse = get_scenario("static").with_overrides(dt=0.2, sensing_range=15.0)
    ctrl.reset(0, {"config": make_config(coarse)})
    assert ctrl.dt == 0.2 and ctrl.sense == 15.0
    assert not np.allclose(ctrl.K, k_default)  # designed for the 0.2 s step
    ctrl.reset(0, {"config": make_config("static")})
    assert np.array_equal(ctrl.K, k_default)  # and back, the same gain
    heavy = RMPCController(RMPCConfig(lqr_r=(0.05, 200.0, 200.0)))
    assert np.abs(heavy.K[1:]).max() < np.abs(k_default[1:]).max()  # dearer fins, softer gain
    with pytest.raises(ValueError, match="lqr_q needs 12"):
        RMPCConfig(lqr_q=(1.0, 2.0))
