"""Collision-risk metrics (paper Sec. 2.3), numpy, vectorised over obstacles.

Shapes broadcast: an AUV position ``(..., 3)`` against obstacles ``(..., K, 3)``.
Positions are NED (m), angles rad, velocities m/s, times s.

* :func:`relative_geometry` -- Eqs. 6-10: obstacle position in the AUV's pitch-yaw frame.
* :func:`cti` -- Eq. 11, the Collision Threat Index, and a continuous variant.
* :func:`dcpa_tcpa` -- 3D closest point of approach under constant velocities.
* :data:`RISK_TERMS` -- the pluggable risk term (``cti``, ``dcpa``, ``tcpa``, ``distance``)
  that the environment uses in both its observation and its reward, chosen by name.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

_EPS_V2 = 1e-12  # (m/s)^2: below this the relative velocity counts as zero


def relative_geometry(
    auv_pos: np.ndarray, theta: np.ndarray | float, psi: np.ndarray | float, obs_pos: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance rho (m), relative pitch beta and yaw alpha (rad) of obstacles seen from the AUV.

    ``Delta = obs_pos - auv_pos`` (NED) is rotated into the frame turned by the AUV's yaw
    ``psi`` and pitch ``theta`` only (Eq. 7): ``[x_r, y_r, z_r] = T1(theta, psi)^T Delta``
    with ``T1 = Rz(psi) Ry(theta)``.  Then ``rho = |[x_r, y_r, z_r]|``,
    ``beta = atan2(z_r, hypot(x_r, y_r))`` (positive below the AUV's nose line, z down)
    and ``alpha = atan2(y_r, x_r)`` (positive to starboard).
    """
    auv_pos = np.asarray(auv_pos, dtype=float)
    obs_pos = np.asarray(obs_pos, dtype=float)
    xr, yr, zr = to_pitch_yaw_frame(obs_pos - auv_pos[..., None, :], theta, psi)
    horiz = np.hypot(xr, yr)
    rho = np.sqrt(horiz * horiz + zr * zr)
    return rho, np.arctan2(zr, horiz), np.arctan2(yr, xr)


def to_pitch_yaw_frame(
    vec: np.ndarray, theta: np.ndarray | float, psi: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Components of NED vectors ``vec`` (..., K, 3) in the frame turned by yaw ``psi`` and
    pitch ``theta`` (...): ``T1(theta, psi)^T vec`` with ``T1 = Rz(psi) Ry(theta)`` (Eq. 7)."""
    vec = np.asarray(vec, dtype=float)
    th = np.asarray(theta, dtype=float)[..., None]
    ps = np.asarray(psi, dtype=float)[..., None]
    cth, sth, cps, sps = np.cos(th), np.sin(th), np.cos(ps), np.sin(ps)
    dx, dy, dz = vec[..., 0], vec[..., 1], vec[..., 2]
    a = cps * dx + sps * dy
    return cth * a - sth * dz, -sps * dx + cps * dy, sth * a + cth * dz


@dataclass(frozen=True)
class CTIParams:
    """CTI coefficients.  The paper leaves them open and asks for k1 > k3 > k2.

    ``k1`` (1/m) weights distance, ``k3`` (1/rad) relative yaw, ``k2`` (1/rad) relative
    pitch (risk decays slower in the vertical, where the AUV manoeuvres worse).
    ``rho_safe`` and ``rho_max`` (m) bound the graded zone.
    """

    k1: float = 0.3
    k2: float = 0.1
    k3: float = 0.2
    rho_safe: float = 1.0
    rho_max: float = 20.0
    variant: str = "continuous"

    def __post_init__(self) -> None:
        if not (self.k1 > self.k3 > self.k2 >= 0):
            raise ValueError("CTI needs k1 > k3 > k2 >= 0 (paper Sec. 2.3)")
        if not (0 <= self.rho_safe < self.rho_max):
            raise ValueError("CTI needs 0 <= rho_safe < rho_max")
        if self.variant not in ("paper", "continuous"):
            raise ValueError("CTI variant must be 'paper' or 'continuous'")


def cti(
    rho: np.ndarray,
    beta: np.ndarray,
    alpha: np.ndarray,
    *,
    k1: float = 0.3,
    k2: float = 0.1,
    k3: float = 0.2,
    rho_safe: float = 1.0,
    rho_max: float = 20.0,
    variant: str = "paper",
) -> np.ndarray:
    """Collision Threat Index in [0, 1] (larger = more dangerous).

    ``variant="paper"`` is Eq. 11 as written: 0 beyond ``rho_max``, 1 within ``rho_safe``,
    ``exp(-(k1 rho + k2 |beta| + k3 |alpha|))`` between.  It jumps at both thresholds.

    ``variant="continuous"`` (the environment's default) keeps the same ingredients but is
    continuous and monotone in rho: with ``s = (rho - rho_safe) / (rho_max - rho_safe)``
    clipped to [0, 1],
    ``CTI = exp(-(k1 (rho - rho_safe) + s (k2 |beta| + k3 |alpha|))) (1 - s^3)``,
    so CTI = 1 at ``rho_safe`` whatever the bearing and falls to 0 at ``rho_max``.
    """
    rho = np.asarray(rho, dtype=float)
    ang = k2 * np.abs(beta) + k3 * np.abs(alpha)
    if variant == "paper":
        out = np.exp(-(k1 * rho + ang))
        out = np.where(rho <= rho_safe, 1.0, out)
        return np.where(rho > rho_max, 0.0, out)
    if variant == "continuous":
        s = np.clip((rho - rho_safe) / (rho_max - rho_safe), 0.0, 1.0)
        dist = np.maximum(rho - rho_safe, 0.0)
        return np.exp(-(k1 * dist + s * ang)) * (1.0 - s**3)
    raise ValueError(f"unknown CTI variant {variant!r} (paper or continuous)")


def dcpa_tcpa(rel_pos: np.ndarray, rel_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """3D distance (m) and time (s) to the closest point of approach.

    ``rel_pos = p_obstacle - p_auv``, ``rel_vel = v_obstacle - v_auv`` (NED), constant
    velocities.  ``TCPA = -r.v / |v|^2`` and ``DCPA = |r + v max(TCPA, 0)|``:

    * receding (TCPA < 0): TCPA is returned as it is (negative: the closest point is in
      the past) and DCPA is the present distance;
    * zero relative velocity (|v|^2 < 1e-12): the distance never changes, so TCPA = 0 and
      DCPA = |r|.
    """
    r = np.asarray(rel_pos, dtype=float)
    v = np.asarray(rel_vel, dtype=float)
    v2 = np.sum(v * v, axis=-1)
    rv = np.sum(r * v, axis=-1)
    moving = v2 >= _EPS_V2
    tcpa = np.where(moving, -rv / np.where(moving, v2, 1.0), 0.0)
    t = np.maximum(tcpa, 0.0)[..., None]
    dcpa = np.linalg.norm(r + v * t, axis=-1)
    return dcpa, tcpa


# ---------------------------------------------------------------- risk terms
@dataclass(frozen=True)
class RiskInputs:
    """What a risk term may use, per obstacle (arrays ``(..., K)``).

    ``clearance``: surface-to-surface distance (m) between the AUV's bounding sphere and
    the obstacle; ``beta``, ``alpha``: relative pitch and yaw (rad); ``dcpa``: the CPA
    distance minus both radii (m); ``tcpa`` (s); ``mask``: obstacle detected.
    """

    clearance: np.ndarray
    beta: np.ndarray
    alpha: np.ndarray
    dcpa: np.ndarray
    tcpa: np.ndarray
    mask: np.ndarray


@dataclass(frozen=True)
class RiskConfig:
    """Parameters of every risk term (each term reads its own)."""

    cti: CTIParams = CTIParams()
    dcpa_range: float = 10.0  # m: DCPA risk is 1 at contact and 0 beyond this miss distance
    tcpa_horizon: float = 20.0  # s: only approaches within this time count
    tcpa_scale: float = 5.0  # s: TCPA risk exp(-tcpa / tcpa_scale)
    distance_range: float = 10.0  # m: basic distance risk 1 at contact, 0 beyond

    def __post_init__(self) -> None:
        if not isinstance(self.cti, CTIParams):
            raise ValueError(f"risk_config.cti is {self.cti!r}, not CTI parameters")
        for name in ("dcpa_range", "tcpa_horizon", "tcpa_scale", "distance_range"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not 0 < v < math.inf:
                raise ValueError(f"risk_config.{name} is {v!r}; it must be a positive number")


def _cti_term(q: RiskInputs, c: RiskConfig) -> np.ndarray:
    p = c.cti
    return cti(
        q.clearance,
        q.beta,
        q.alpha,
        k1=p.k1,
        k2=p.k2,
        k3=p.k3,
        rho_safe=p.rho_safe,
        rho_max=p.rho_max,
        variant=p.variant,
    )


def _dcpa_term(q: RiskInputs, c: RiskConfig) -> np.ndarray:
    approaching = (q.tcpa >= 0.0) & (q.tcpa <= c.tcpa_horizon)
    r = np.clip(1.0 - np.maximum(q.dcpa, 0.0) / c.dcpa_range, 0.0, 1.0)
    return np.where(approaching, r, 0.0)


def _tcpa_term(q: RiskInputs, c: RiskConfig) -> np.ndarray:
    approaching = (q.tcpa >= 0.0) & (q.tcpa <= c.tcpa_horizon)
    return np.where(approaching, np.exp(-np.maximum(q.tcpa, 0.0) / c.tcpa_scale), 0.0)


def _distance_term(q: RiskInputs, c: RiskConfig) -> np.ndarray:
    return np.clip(1.0 - np.maximum(q.clearance, 0.0) / c.distance_range, 0.0, 1.0)


#: name -> risk function (inputs, config) -> risk in [0, 1] per obstacle
RISK_TERMS: dict[str, Callable[[RiskInputs, RiskConfig], np.ndarray]] = {
    "cti": _cti_term,
    "dcpa": _dcpa_term,
    "tcpa": _tcpa_term,
    "distance": _distance_term,
}


def risk_term(name: str) -> Callable[[RiskInputs, RiskConfig], np.ndarray]:
    """The risk function registered under ``name``; undetected obstacles must be masked by
    the caller."""
    try:
        return RISK_TERMS[name]
    except KeyError:
        raise ValueError(
            f"unknown risk term {name!r}; choose from {', '.join(RISK_TERMS)}"
        ) from None
