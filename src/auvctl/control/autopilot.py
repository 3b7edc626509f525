"""Heading, depth and speed autopilots designed by LQR on the shared model's linearisation.

The open-loop REMUS 100 is unstable in pitch and drifts in yaw (docs/model.md), so every
guidance law (potential fields, MPC fallbacks, C-APF-TD3's tracking layer) needs inner
loops.  The gains come from python-control's ``lqr`` on subsystems of the CasADi model's
Jacobian at cruise; nothing is tuned by hand except the weights below.

* Lateral loop: states ``[v, p, r, phi, psi - psi_d, integral(psi - psi_d)]`` -> rudder.
* Vertical loop: states ``[w, q, theta, z - z_ref, integral(z - z_ref)]`` -> stern plane,
  where ``z_ref`` moves at the commanded depth rate (so a flight-path command becomes a
  moving depth reference, and the integral removes the 7 N buoyancy offset).
* Speed: trim thrust for the commanded speed plus a proportional term.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from auvctl.model import AUVModel, initial_state
from auvctl.model.remus100 import rotation_matrix

LAT_IDX = (7, 9, 11, 3, 5)  # v, p, r, phi, psi
LON_IDX = (8, 10, 4, 2)  # w, q, theta, z


@dataclass(frozen=True)
class AutopilotWeights:
    """LQR weights (state deviations in SI units and rad, inputs in rad)."""

    q_lat: tuple[float, ...] = (1.0, 0.5, 2.0, 0.5, 4.0, 0.05)
    r_lat: float = 5.0
    q_lon: tuple[float, ...] = (1.0, 4.0, 8.0, 0.5, 0.02)
    r_lon: float = 40.0
    speed_gain: float = 6.0  # N per m/s of surge error
    depth_error_max: float = 3.0  # m, anti-windup bound on z - z_ref
    cruise_speed: float = 1.5  # m/s, linearisation point


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _body(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """NED vector v in the body frame of state x: R_b^n(phi, theta, psi)^T v."""
    return rotation_matrix(x[3], x[4], x[5]).T @ np.asarray(v, dtype=float)


class Autopilot:
    """Tracks heading psi_d (rad), flight-path angle gamma_d (rad, positive climbs) and
    speed (m/s); ``command`` returns actuator inputs [thrust N, rudder rad, stern rad]."""

    def __init__(
        self, model: AUVModel | None = None, weights: AutopilotWeights | None = None
    ) -> None:
        self.model = model or AUVModel()
        self.w = weights or AutopilotWeights()
        self.k_lat, self.k_lon = self.design(self.model, self.w)
        self.u_min, self.u_max = self.model.u_min, self.model.u_max
        self.reset()

    @staticmethod
    def design(model: AUVModel, w: AutopilotWeights) -> tuple[np.ndarray, np.ndarray]:
        """LQR gains of the lateral (1x6) and vertical (1x5) loops at cruise speed."""
        u0 = w.cruise_speed
        x0 = initial_state(z=20.0, u0=u0)
        u = np.array([model.trim_thrust(u0), 0.0, 0.0])
        A, B = (np.asarray(m) for m in model.f_jac(x0, u, np.zeros(3)))
        li = list(LAT_IDX)
        a_lat = np.zeros((6, 6))
        a_lat[:5, :5] = A[np.ix_(li, li)]
        a_lat[5, 4] = 1.0  # integral of the heading error (removes the propeller-roll offset)
        b_lat = np.zeros((6, 1))
        b_lat[:5, 0] = B[li, 1]
        k_lat, _, _ = control.lqr(a_lat, b_lat, np.diag(w.q_lat), [[w.r_lat]])
        lo = list(LON_IDX)
        a_lon = np.zeros((5, 5))
        a_lon[:4, :4] = A[np.ix_(lo, lo)]
        a_lon[4, 3] = 1.0  # integral of the depth error
        b_lon = np.zeros((5, 1))
        b_lon[:4, 0] = B[lo, 2]
        k_lon, _, _ = control.lqr(a_lon, b_lon, np.diag(w.q_lon), [[w.r_lon]])
        return np.asarray(k_lat).ravel(), np.asarray(k_lon).ravel()

    def reset(self, z: float | None = None) -> None:
        """Forget the depth reference and the integrator (call at episode start)."""
        self.z_ref = z
        self.z_int = 0.0
        self.psi_int = 0.0

    def command(
        self,
        x: np.ndarray,
        psi_d: float,
        gamma_d: float,
        speed_d: float,
        dt: float,
        v_c: np.ndarray | None = None,
    ) -> np.ndarray:
        """Actuator inputs for state ``x`` (12,) tracking heading ``psi_d``, flight-path angle
        ``gamma_d`` and speed through the water ``speed_d``; ``v_c`` is the current (NED m/s).
        The loops feed back velocities relative to the water."""
        if self.z_ref is None:
            self.z_ref = float(x[2])
        nu_r = x[6:9] - _body(x, v_c) if v_c is not None else x[6:9]
        speed = max(float(nu_r[0]), 0.3)
        # moving depth reference (z down: climbing decreases z)
        self.z_ref += -speed * math.sin(gamma_d) * dt
        ez = float(np.clip(x[2] - self.z_ref, -self.w.depth_error_max, self.w.depth_error_max))
        self.z_ref = float(x[2]) - ez
        self.z_int = float(np.clip(self.z_int + ez * dt, -20.0, 20.0))
        e_psi = _wrap(float(x[5]) - psi_d)
        # integrate only near the target heading: no wind-up during large turns
        if abs(e_psi) < math.radians(20.0):
            self.psi_int = float(np.clip(self.psi_int + e_psi * dt, -5.0, 5.0))
        lat = np.array([nu_r[1], x[9], x[11], x[3], e_psi, self.psi_int])
        lon = np.array([nu_r[2], x[10], x[4], ez, self.z_int])
        rudder = -float(self.k_lat @ lat)
        stern = -float(self.k_lon @ lon)
        thrust = self.model.trim_thrust(speed_d) + self.w.speed_gain * (speed_d - float(nu_r[0]))
        u = np.array([thrust, rudder, stern])
        return np.clip(u, self.u_min, self.u_max)
