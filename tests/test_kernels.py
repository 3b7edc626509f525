"""The compiled kernels against the numpy reference implementations."""

import numpy as np
import pytest

from auvctl import kernels as K
from auvctl.env import evaluate as E
from auvctl.env import layout as L
from auvctl.env.engine import risk_parameters
from auvctl.risk import RISK_TERMS, RiskConfig, RiskInputs, cti, dcpa_tcpa, relative_geometry
from auvctl.world import noise


def test_noise_kernel_matches_numpy():
    keys = np.array([1, 2**40 + 7, 2**63 - 5], dtype=np.uint64)
    steps = np.array([0, 17, 123456])
    ref = noise.normal(keys, steps, 6)
    for i in range(3):
        for j in range(6):
            assert K.normal(keys[i], steps[i], j, 6) == pytest.approx(ref[i, j], abs=1e-12)


def test_noise_is_standard_normal():
    x = noise.normal(np.arange(2000, dtype=np.uint64), 5, 50).ravel()
    assert abs(x.mean()) < 0.01 and abs(x.std() - 1) < 0.01


@pytest.mark.parametrize("variant", ["paper", "continuous"])
def test_cti_kernel_matches_numpy(variant):
    rng = np.random.default_rng(0)
    rho, b, a = rng.uniform(-1, 25, 500), rng.uniform(-1.6, 1.6, 500), rng.uniform(-3.1, 3.1, 500)
    ref = cti(rho, b, a, variant=variant)
    got = [
        E.cti_scalar(r, bb, aa, 0.3, 0.1, 0.2, 1.0, 20.0, variant == "continuous")
        for r, bb, aa in zip(rho, b, a, strict=True)
    ]
    assert np.allclose(got, ref, atol=1e-14)


def test_risk_kernel_matches_risk_terms():
    rng = np.random.default_rng(1)
    n = 400
    q = RiskInputs(
        clearance=rng.uniform(-1, 25, n),
        beta=rng.uniform(-1.5, 1.5, n),
        alpha=rng.uniform(-3, 3, n),
        dcpa=rng.uniform(-1, 25, n),
        tcpa=rng.uniform(-5, 30, n),
        mask=np.ones(n, bool),
    )
    cfg = RiskConfig()
    fp = np.zeros(L.N_FP)
    for name, value in risk_parameters(cfg).items():
        fp[L.FLOAT_PARAMETERS.index(name)] = value
    for name, fn in RISK_TERMS.items():
        ref = fn(q, cfg)
        got = [
            E.risk_scalar(
                L.RISK_IDS[name],
                q.clearance[i],
                q.beta[i],
                q.alpha[i],
                q.dcpa[i],
                q.tcpa[i],
                fp,
                True,
            )
            for i in range(n)
        ]
        assert np.allclose(got, ref, atol=1e-14), name


@pytest.mark.parametrize("risk", ["cti", "dcpa", "tcpa"])
def test_env_observation_matches_numpy_geometry(risk):
    from auvctl.env.gym_env import AUVAvoidEnv
    from auvctl.model.remus100 import rotation_matrix

    env = AUVAvoidEnv(scenario="high-speed", risk=risk)
    env.reset(seed=4)
    for _ in range(30):
        env.step(np.array([0.2, 0.1, -0.05]))
    c = env.core
    x = c.sim.x[0]
    ob = c.obstacles
    m = int(ob.count[0])
    # make the case certain: obstacle 0 8 m ahead, closing at 1 m/s, then re-evaluate
    ahead = np.array([np.cos(x[5]), np.sin(x[5]), 0.0])
    ob.pos[0, 0] = x[:3] + 8.0 * ahead
    ob.vel[0, 0] = -1.0 * ahead
    c.refresh()
    obs = c.observe()[0]
    rho, beta, alpha = relative_geometry(x[:3], x[4], x[5], ob.pos[0, :m])
    radii = ob.radius[0, :m] + c.config.scenario.auv_radius
    clear = rho - radii
    assert np.allclose(c.clearance[0, :m], clear, atol=1e-12)
    j = int(np.argmin(clear))
    assert clear[j] <= c.config.scenario.sensing_range  # the nearest slot is filled
    slot = obs[L.N_AUV : L.N_AUV + L.N_OBSF]
    assert slot[L.S_PRESENT] == 1.0
    assert slot[L.S_CLEAR] == pytest.approx(clear[j] / 20.0, abs=1e-6)
    assert slot[L.S_ELEV] == pytest.approx(beta[j] / (np.pi / 2), abs=1e-6)
    assert slot[L.S_SIN] == pytest.approx(np.sin(alpha[j]), abs=1e-6)
    assert slot[L.S_RADIUS] == pytest.approx(ob.radius[0, j] / L.SCALE_RADIUS, abs=1e-6)
    # the vehicle's features and the current, named and scaled by the layout
    rot = rotation_matrix(x[3], x[4], x[5])
    names = L.observation_names(c.config.observation.k_nearest)
    got = dict(zip(names, obs, strict=True))
    assert got["surge"] == pytest.approx(x[6] / L.SCALE_SURGE, abs=1e-6)
    assert got["pitch"] == pytest.approx(x[4] / L.SCALE_PITCH, abs=1e-6)
    assert got["goal_distance"] == pytest.approx(
        np.linalg.norm(c.goal[0] - x[:3]) / L.SCALE_GOAL, abs=1e-6
    )
    body_current = rot.T @ c.vc[0] / L.SCALE_CURRENT
    assert [got[k] for k in L.CURRENT_FEATURES] == pytest.approx(body_current, abs=1e-6)
    # the env's risk of every detected obstacle is the numpy risk term on numpy DCPA/TCPA
    v_ned = rotation_matrix(x[3], x[4], x[5]) @ x[6:9]
    d, t = dcpa_tcpa(ob.pos[0, :m] - x[:3], ob.vel[0, :m] - v_ned)
    seen = clear <= c.config.scenario.sensing_range
    q = RiskInputs(clear, beta, alpha, d - radii, t, seen)
    ref = RISK_TERMS[risk](q, c.config.risk_config)
    assert np.allclose(c.risk[0, :m][seen], ref[seen], atol=1e-9)
    assert ref[j] > 0.0  # an approaching obstacle 8 m ahead is a risk under every term
    assert slot[L.S_RISK] == pytest.approx(ref[j], abs=1e-6)


def test_map_action():
    out = np.zeros((2, 3))
    lo, hi = np.array([0.0, -0.2, -0.2]), np.array([9.0, 0.2, 0.2])
    assert K.map_action(np.array([[-1.0, 0.0, 1.0], [1e9, -1e300, 0.5]]), lo, hi, out) == -1
    assert np.allclose(out, [[0.0, 0.0, 0.2], [9.0, -0.2, 0.1]])
    assert K.map_action(np.array([[0.0, np.nan, 0.0]]), lo, hi, np.zeros((1, 3))) == 1
    assert K.map_action(np.array([[0.0, 0.0, -np.inf]]), lo, hi, np.zeros((1, 3))) == 2
