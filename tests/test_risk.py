import math

import numpy as np
import pytest

from auvctl.risk import (
    RISK_TERMS,
    CTIParams,
    RiskConfig,
    RiskInputs,
    cti,
    dcpa_tcpa,
    relative_geometry,
    risk_term,
)


def test_relative_geometry_level_and_rotated():
    rho, beta, alpha = relative_geometry(np.zeros(3), 0.0, 0.0, np.array([[10.0, 0, 0]]))
    assert rho[0] == pytest.approx(10) and beta[0] == pytest.approx(0) and alpha[0] == 0
    # heading east: an obstacle to the north is on the port side (alpha = -90 deg)
    _, _, alpha = relative_geometry(np.zeros(3), 0.0, math.pi / 2, np.array([[5.0, 0, 0]]))
    assert alpha[0] == pytest.approx(-math.pi / 2)
    # obstacle straight below (z down) a level AUV: beta = +90 deg
    _, beta, _ = relative_geometry(np.zeros(3), 0.0, 0.0, np.array([[0.0, 0, 3.0]]))
    assert beta[0] == pytest.approx(math.pi / 2)
    # nose pitched up 30 deg, obstacle ahead on the horizon appears below the nose line
    _, beta, _ = relative_geometry(np.zeros(3), math.radians(30), 0.0, np.array([[10.0, 0, 0]]))
    assert beta[0] == pytest.approx(math.radians(30))


def test_relative_geometry_broadcasts_over_batch():
    auv = np.zeros((4, 3))
    obs = np.random.default_rng(0).normal(size=(4, 5, 3))
    rho, beta, alpha = relative_geometry(auv, np.zeros(4), np.zeros(4), obs)
    assert rho.shape == beta.shape == alpha.shape == (4, 5)
    assert np.allclose(rho, np.linalg.norm(obs, axis=-1))


@pytest.mark.parametrize("variant", ["paper", "continuous"])
def test_cti_range_and_monotone_in_rho(variant):
    rho = np.linspace(0, 30, 301)
    for b, a in [(0, 0), (0.3, 1.0), (1.5, 3.0)]:
        v = cti(rho, np.full_like(rho, b), np.full_like(rho, a), variant=variant)
        assert np.all((v >= 0) & (v <= 1))
        assert np.all(np.diff(v) <= 1e-15)


def test_cti_paper_piecewise_cases():
    p = {"k1": 0.3, "k2": 0.1, "k3": 0.2, "rho_safe": 1.0, "rho_max": 20.0, "variant": "paper"}
    assert cti(np.array(0.5), 0.2, 0.4, **p) == 1.0
    assert cti(np.array(1.0), 0.2, 0.4, **p) == 1.0
    assert cti(np.array(20.5), 0.0, 0.0, **p) == 0.0
    assert cti(np.array(5.0), 0.2, -0.4, **p) == pytest.approx(math.exp(-(1.5 + 0.02 + 0.08)))


def test_cti_continuous_is_continuous_at_thresholds():
    p = {"rho_safe": 1.0, "rho_max": 20.0, "variant": "continuous"}
    assert cti(np.array(1.0), 1.0, 2.0, **p) == pytest.approx(1.0)
    assert cti(np.array(20.0), 0.0, 0.0, **p) == pytest.approx(0.0)
    assert cti(np.array(1.0 + 1e-9), 1.0, 2.0, **p) == pytest.approx(1.0, abs=1e-6)
    assert cti(np.array(20.0 - 1e-9), 0.0, 0.0, **p) == pytest.approx(0.0, abs=1e-6)


def test_cti_prefers_head_on_over_abeam_and_vertical():
    head = cti(np.array(5.0), 0.0, 0.0)
    abeam = cti(np.array(5.0), 0.0, math.pi / 2)
    vertical = cti(np.array(5.0), math.pi / 2, 0.0)
    assert head > vertical > abeam  # k3 > k2: yaw offset lowers the risk more than pitch


def test_cti_params_enforce_paper_ordering():
    with pytest.raises(ValueError, match="k1 > k3 > k2"):
        CTIParams(k1=0.1, k2=0.2, k3=0.3)


def test_dcpa_tcpa_hand_cases():
    # head-on: 20 m apart, closing at 2 m/s -> TCPA 10 s, DCPA 0
    d, t = dcpa_tcpa(np.array([20.0, 0, 0]), np.array([-2.0, 0, 0]))
    assert t == pytest.approx(10) and d == pytest.approx(0, abs=1e-12)
    # crossing: obstacle 10 m ahead and 10 m to starboard moving west at the AUV's speed
    d, t = dcpa_tcpa(np.array([10.0, 10.0, 0]), np.array([-1.0, -1.0, 0]))
    assert t == pytest.approx(10) and d == pytest.approx(0, abs=1e-12)
    # offset crossing: misses by 5 m in depth
    d, t = dcpa_tcpa(np.array([10.0, 0, 5.0]), np.array([-1.0, 0, 0]))
    assert t == pytest.approx(10) and d == pytest.approx(5)
    # parallel, same velocity: zero relative velocity -> TCPA 0, DCPA = distance
    d, t = dcpa_tcpa(np.array([3.0, 4.0, 0]), np.zeros(3))
    assert t == 0 and d == pytest.approx(5)
    # receding: TCPA negative, DCPA is the present distance
    d, t = dcpa_tcpa(np.array([10.0, 0, 0]), np.array([1.0, 0, 0]))
    assert t == pytest.approx(-10) and d == pytest.approx(10)
    # vectorised
    r = np.broadcast_to([1.0, 0, 0], (2, 3, 3))
    d, t = dcpa_tcpa(r, -r)
    assert d.shape == t.shape == (2, 3)


def test_risk_terms_by_name_in_unit_interval():
    rng = np.random.default_rng(2)
    q = RiskInputs(
        clearance=rng.uniform(-1, 30, 50),
        beta=rng.uniform(-1.5, 1.5, 50),
        alpha=rng.uniform(-3, 3, 50),
        dcpa=rng.uniform(-1, 30, 50),
        tcpa=rng.uniform(-10, 40, 50),
        mask=np.ones(50, bool),
    )
    for name in RISK_TERMS:
        r = risk_term(name)(q, RiskConfig())
        assert r.shape == (50,) and np.all((r >= 0) & (r <= 1)), name
    with pytest.raises(ValueError, match="unknown risk term"):
        risk_term("ttc")


def test_dcpa_and_tcpa_terms_ignore_receding_obstacles():
    q = RiskInputs(
        clearance=np.array([2.0]),
        beta=np.zeros(1),
        alpha=np.zeros(1),
        dcpa=np.array([0.0]),
        tcpa=np.array([-3.0]),
        mask=np.ones(1, bool),
    )
    assert risk_term("dcpa")(q, RiskConfig())[0] == 0.0
    assert risk_term("tcpa")(q, RiskConfig())[0] == 0.0
    assert risk_term("distance")(q, RiskConfig())[0] > 0.0
