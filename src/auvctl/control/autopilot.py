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

``Autopilot.command`` runs as one numba kernel (:func:`autopilot_step`, ~1 us, against
~80 us for the same arithmetic on numpy's 3-vectors); ``command_reference`` is the numpy
form it is tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from auvctl.control.base import input_to_action
from auvctl.control.lqr import care_gain
from auvctl.kernels import HAVE_NUMBA, njit
from auvctl.model import AUVModel, initial_state
from auvctl.model.remus100 import rotation_matrix
from auvctl.numerics import dot, matvec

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
    return matvec(rotation_matrix(x[3], x[4], x[5]).T, v)


@njit(cache=True)
def autopilot_step(  # type: ignore[no-untyped-def]
    x, psi_d, gamma_d, speed_d, dt, vc, k_lat, k_lon, par, st, u_min, u_max, out
):
    """One step of :meth:`Autopilot.command` in scalars.

    ``par`` = [speed_gain, depth_error_max, X_uu]; ``st`` (updated in place) = [z_ref
    (NaN: not set), z_int, psi_int]; ``vc`` the current (NED m/s; zeros for none); ``out``
    receives [thrust N, rudder rad, stern rad]."""
    if math.isnan(st[0]):
        st[0] = x[2]
    cphi, sphi = math.cos(x[3]), math.sin(x[3])
    cth, sth = math.cos(x[4]), math.sin(x[4])
    cps, sps = math.cos(x[5]), math.sin(x[5])
    # R_b^n (ZYX) transposed times vc: the current in the body frame
    cu = cps * cth * vc[0] + sps * cth * vc[1] - sth * vc[2]
    cv = (
        (-sps * cphi + cps * sth * sphi) * vc[0]
        + (cps * cphi + sphi * sth * sps) * vc[1]
        + cth * sphi * vc[2]
    )
    cw = (
        (sps * sphi + cps * cphi * sth) * vc[0]
        + (-cps * sphi + sth * sps * cphi) * vc[1]
        + cth * cphi * vc[2]
    )
    ur, vr, wr = x[6] - cu, x[7] - cv, x[8] - cw
    speed = max(ur, 0.3)
    st[0] += -speed * math.sin(gamma_d) * dt
    ez = min(max(x[2] - st[0], -par[1]), par[1])
    st[0] = x[2] - ez
    st[1] = min(max(st[1] + ez * dt, -20.0), 20.0)
    e_psi = (x[5] - psi_d + math.pi) % (2.0 * math.pi) - math.pi
    if abs(e_psi) < math.radians(20.0):
        st[2] = min(max(st[2] + e_psi * dt, -5.0), 5.0)
    rudder = -(
        k_lat[0] * vr + k_lat[1] * x[9] + k_lat[2] * x[11] + k_lat[3] * x[3]
        + k_lat[4] * e_psi + k_lat[5] * st[2]
    )  # fmt: skip
    stern = -(k_lon[0] * wr + k_lon[1] * x[10] + k_lon[2] * x[4] + k_lon[3] * ez + k_lon[4] * st[1])
    thrust = -par[2] * speed_d * abs(speed_d) + par[0] * (speed_d - ur)
    out[0] = min(max(thrust, u_min[0]), u_max[0])
    out[1] = min(max(rudder, u_min[1]), u_max[1])
    out[2] = min(max(stern, u_min[2]), u_max[2])
    return out


@njit(cache=True)
def autopilot_action(  # type: ignore[no-untyped-def]
    x, psi_d, gamma_d, speed_d, dt, vc, k_lat, k_lon, par, st, u_min, u_max, out
):
    """:func:`autopilot_step`, then the inputs as the environment's normalised action in
    [-1, 1] (``auvctl.control.base.input_to_action``)."""
    autopilot_step(x, psi_d, gamma_d, speed_d, dt, vc, k_lat, k_lon, par, st, u_min, u_max, out)
    for i in range(3):
        a = 2.0 * (out[i] - u_min[i]) / (u_max[i] - u_min[i]) - 1.0
        out[i] = min(max(a, -1.0), 1.0)
    return out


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
        self._par = np.array(
            [self.w.speed_gain, self.w.depth_error_max, float(self.model.params["X_uu"])]
        )
        self._zero = np.zeros(3)
        self._st = np.array([np.nan, 0.0, 0.0])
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
        k_lat = care_gain(a_lat, b_lat, np.diag(w.q_lat), np.array([[w.r_lat]]))
        lo = list(LON_IDX)
        a_lon = np.zeros((5, 5))
        a_lon[:4, :4] = A[np.ix_(lo, lo)]
        a_lon[4, 3] = 1.0  # integral of the depth error
        b_lon = np.zeros((5, 1))
        b_lon[:4, 0] = B[lo, 2]
        k_lon = care_gain(a_lon, b_lon, np.diag(w.q_lon), np.array([[w.r_lon]]))
        return k_lat.ravel(), k_lon.ravel()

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
        if not HAVE_NUMBA:
            return self.command_reference(x, psi_d, gamma_d, speed_d, dt, v_c)
        return self._compiled(autopilot_step, x, psi_d, gamma_d, speed_d, dt, v_c)

    def action(
        self,
        x: np.ndarray,
        psi_d: float,
        gamma_d: float,
        speed_d: float,
        dt: float,
        v_c: np.ndarray | None = None,
    ) -> np.ndarray:
        """:meth:`command` as the environment's normalised action in [-1, 1]."""
        if not HAVE_NUMBA:
            u = self.command_reference(x, psi_d, gamma_d, speed_d, dt, v_c)
            return input_to_action(u, self.u_min, self.u_max)
        return self._compiled(autopilot_action, x, psi_d, gamma_d, speed_d, dt, v_c)

    def _compiled(
        self,
        kernel: Any,
        x: np.ndarray,
        psi_d: float,
        gamma_d: float,
        speed_d: float,
        dt: float,
        v_c: np.ndarray | None,
    ) -> np.ndarray:
        vc = self._zero if v_c is None else np.asarray(v_c, dtype=np.float64)
        return kernel(  # type: ignore[no-any-return]
            np.asarray(x, dtype=np.float64), float(psi_d), float(gamma_d), float(speed_d),
            float(dt), vc, self.k_lat, self.k_lon, self._par, self._st, self.u_min,
            self.u_max, np.empty(3),
        )  # fmt: skip

    # the loop states live in one array the kernel updates: [z_ref (NaN: unset), z_int, psi_int]
    @property
    def z_ref(self) -> float | None:
        return None if math.isnan(self._st[0]) else float(self._st[0])

    @z_ref.setter
    def z_ref(self, value: float | None) -> None:
        self._st[0] = np.nan if value is None else value

    @property
    def z_int(self) -> float:
        return float(self._st[1])

    @z_int.setter
    def z_int(self, value: float) -> None:
        self._st[1] = value

    @property
    def psi_int(self) -> float:
        return float(self._st[2])

    @psi_int.setter
    def psi_int(self, value: float) -> None:
        self._st[2] = value

    def command_reference(
        self,
        x: np.ndarray,
        psi_d: float,
        gamma_d: float,
        speed_d: float,
        dt: float,
        v_c: np.ndarray | None = None,
    ) -> np.ndarray:
        """The numpy form of :meth:`command` (same arguments, same state updates)."""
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
        rudder = -dot(self.k_lat, lat)
        stern = -dot(self.k_lon, lon)
        thrust = self.model.trim_thrust(speed_d) + self.w.speed_gain * (speed_d - float(nu_r[0]))
        u = np.array([thrust, rudder, stern])
        return np.clip(u, self.u_min, self.u_max)
