"""The REMUS 100 6-DOF model, written once as CasADi symbolic expressions.

Frames and conventions (Fossen 2011; Prestero 2001):

* ``eta = [x, y, z, phi, theta, psi]``: position in NED (m), ZYX Euler angles (rad).
* ``nu = [u, v, w, p, q, r]``: body-frame linear (m/s) and angular (rad/s) velocity,
  body origin at the centre of buoyancy, x forward, y starboard, z down.
* State ``x = [eta, nu]`` (12), input ``u = [thrust (N), rudder delta_r (rad),
  stern plane delta_s (rad)]``, parameter ``v_c``: current velocity in NED (m/s).
* Prestero's sign conventions: positive rudder turns the vehicle to **port** (r < 0);
  positive stern plane pitches the nose **down** (q < 0, the vehicle dives).

Hydrodynamic terms (drag, lift, added-mass Coriolis) act on the velocity relative to
the water ``nu_r = nu - [R^T v_c, 0]`` (irrotational current, Fossen 2011 Sec. 10.3);
rigid-body terms act on ``nu``.  For a current that is constant in NED the body-frame
current changes only by rotation, ``d/dt (R^T v_c) = -omega x (R^T v_c)``, which enters
through the added-mass term ``M_A nu_r_dot``.

Everything downstream (the simulator, the MPC's Jacobians) evaluates these expressions;
there is no second copy of the dynamics.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from auvctl.model import mismatch as mm
from auvctl.model.mismatch import GROUP_OF
from auvctl.model.parameters import Parameters, remus100_parameters

STATE_NAMES: tuple[str, ...] = ("x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r")
INPUT_NAMES: tuple[str, ...] = ("thrust", "delta_r", "delta_s")
NX = 12
NU = 3
NC = 3


def rotation_body_to_ned(phi: ca.SX, theta: ca.SX, psi: ca.SX) -> ca.SX:
    """R_b^n(phi, theta, psi), ZYX convention: v_ned = R @ v_body."""
    return _rotation(
        ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta), ca.sin(psi), ca.cos(psi)
    )


def euler_rate_matrix(phi: ca.SX, theta: ca.SX) -> ca.SX:
    """T(phi, theta): [phi_dot, theta_dot, psi_dot] = T @ [p, q, r]; singular at +-90 deg pitch."""
    return _euler_rate(ca.sin(phi), ca.cos(phi), ca.sin(theta), ca.cos(theta))


def _rotation(sphi, cphi, sth, cth, spsi, cpsi):  # type: ignore[no-untyped-def]
    return ca.vertcat(
        ca.horzcat(cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth),
        ca.horzcat(spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi),
        ca.horzcat(-sth, cth * sphi, cth * cphi),
    )


def _euler_rate(sphi, cphi, sth, cth):  # type: ignore[no-untyped-def]
    inv_c = 1 / cth
    tth = sth * inv_c
    return ca.vertcat(
        ca.horzcat(1, sphi * tth, cphi * tth),
        ca.horzcat(0, cphi, -sphi),
        ca.horzcat(0, sphi * inv_c, cphi * inv_c),
    )


def rotation_matrix(phi: float, theta: float, psi: float) -> np.ndarray:
    """Numeric R_b^n (3 x 3, ZYX): the same matrix as :func:`rotation_body_to_ned`."""
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(theta), math.sin(theta)
    cps, sps = math.cos(psi), math.sin(psi)
    return np.array(
        [
            [cps * cth, -sps * cphi + cps * sth * sphi, sps * sphi + cps * cphi * sth],
            [sps * cth, cps * cphi + sphi * sth * sps, -cps * sphi + sth * sps * cphi],
            [-sth, cth * sphi, cth * cphi],
        ]
    )


def mass_matrices(P: Parameters) -> tuple[np.ndarray, np.ndarray]:
    """Rigid-body and added mass matrices (M_RB, M_A), 6x6, body frame about the CB."""
    m, xg, yg, zg = P["m"], P["x_G"], P["y_G"], P["z_G"]
    M_RB = np.array(
        [
            [m, 0, 0, 0, m * zg, -m * yg],
            [0, m, 0, -m * zg, 0, m * xg],
            [0, 0, m, m * yg, -m * xg, 0],
            [0, -m * zg, m * yg, P["I_xx"], 0, 0],
            [m * zg, 0, -m * xg, 0, P["I_yy"], 0],
            [-m * yg, m * xg, 0, 0, 0, P["I_zz"]],
        ]
    )
    M_A = -np.array(
        [
            [P["X_udot"], 0, 0, 0, 0, 0],
            [0, P["Y_vdot"], 0, 0, 0, P["Y_rdot"]],
            [0, 0, P["Z_wdot"], 0, P["Z_qdot"], 0],
            [0, 0, 0, P["K_pdot"], 0, 0],
            [0, 0, P["M_wdot"], 0, P["M_qdot"], 0],
            [0, P["N_vdot"], 0, 0, 0, P["N_rdot"]],
        ]
    )
    return M_RB, M_A


@dataclass
class AUVModel:
    """The symbolic REMUS 100 model and the CasADi Functions built from it.

    Attributes (all :class:`casadi.Function`):

    * ``f(x, u, v_c) -> x_dot``: continuous dynamics.
    * ``step(x, u, v_c, dt) -> x_next``: RK4 over ``dt`` seconds with ``n_substeps``.
    * ``actuate(u_cmd, u_prev, dt) -> u_applied``: saturation and fin slew-rate limit.
    * ``sim_step(x, u_cmd, u_prev, v_c, dt) -> (x_next, u_applied)``: ``actuate`` then ``step``.
    * ``f_jac(x, u, v_c) -> (A, B)``: continuous Jacobians d f/d x, d f/d u.
    * ``step_jac(x, u, v_c, dt) -> (x_next, A_d, B_d)``: discrete step and its Jacobians.
    """

    params: Parameters = field(default_factory=remus100_parameters)
    n_substeps: int = 2

    def __post_init__(self) -> None:
        if self.n_substeps < 1:
            raise ValueError("n_substeps must be >= 1")
        self.x_sym = ca.SX.sym("x", NX)
        self.u_sym = ca.SX.sym("u", NU)
        self.vc_sym = ca.SX.sym("v_c", NC)
        xdot = self._dynamics(self.x_sym, self.u_sym, self.vc_sym)
        self.f = ca.Function(
            "auv_f", [self.x_sym, self.u_sym, self.vc_sym], [xdot], ["x", "u", "v_c"], ["x_dot"]
        )

        dt = ca.SX.sym("dt")
        x_next = self._rk4(self.x_sym, self.u_sym, self.vc_sym, dt)
        self.step = ca.Function(
            "auv_step",
            [self.x_sym, self.u_sym, self.vc_sym, dt],
            [x_next],
            ["x", "u", "v_c", "dt"],
            ["x_next"],
        )

        u_prev = ca.SX.sym("u_prev", NU)
        u_app = self._actuate(self.u_sym, u_prev, dt)
        self.actuate = ca.Function(
            "auv_actuate",
            [self.u_sym, u_prev, dt],
            [u_app],
            ["u_cmd", "u_prev", "dt"],
            ["u_applied"],
        )
        x_next_sim = self._rk4(self.x_sym, u_app, self.vc_sym, dt)
        self.sim_step = ca.Function(
            "auv_sim_step",
            [self.x_sym, self.u_sym, u_prev, self.vc_sym, dt],
            [x_next_sim, u_app],
            ["x", "u_cmd", "u_prev", "v_c", "dt"],
            ["x_next", "u_applied"],
        )
        self.f_jac = ca.Function(
            "auv_f_jac",
            [self.x_sym, self.u_sym, self.vc_sym],
            [ca.jacobian(xdot, self.x_sym), ca.jacobian(xdot, self.u_sym)],
            ["x", "u", "v_c"],
            ["A", "B"],
        )
        self.step_jac = ca.Function(
            "auv_step_jac",
            [self.x_sym, self.u_sym, self.vc_sym, dt],
            [x_next, ca.jacobian(x_next, self.x_sym), ca.jacobian(x_next, self.u_sym)],
            ["x", "u", "v_c", "dt"],
            ["x_next", "A_d", "B_d"],
        )

    @functools.cached_property
    def plant_sim_step(self) -> ca.Function:
        """``(x, u_cmd, u_prev, w, dt) -> (x_next, u_applied)``: :attr:`sim_step` of a
        perturbed plant, ``w = [v_c (3), plant vector]`` (:mod:`auvctl.model.mismatch`),
        so the simulator's compiled driver serves it as it serves the nominal step."""
        x, u = self.x_sym, self.u_sym
        w = ca.SX.sym("w", NC + mm.N_PLANT)
        u_prev, dt = ca.SX.sym("u_prev", NU), ca.SX.sym("dt")
        u_app = self._actuate(u, u_prev, dt)
        x_next = self._rk4(x, u_app, w[:NC], dt, w[NC:])
        return ca.Function(
            "auv_plant_step",
            [x, u, u_prev, w, dt],
            [x_next, u_app],
            ["x", "u_cmd", "u_prev", "w", "dt"],
            ["x_next", "u_applied"],
        )

    # ------------------------------------------------------------------ limits
    @property
    def u_min(self) -> np.ndarray:
        """Lower input bounds [N, rad, rad]."""
        P = self.params
        return np.array([P["thrust_min"], -P["delta_max"], -P["delta_max"]])

    @property
    def u_max(self) -> np.ndarray:
        """Upper input bounds [N, rad, rad]."""
        P = self.params
        return np.array([P["thrust_max"], P["delta_max"], P["delta_max"]])

    def trim_thrust(self, speed: float) -> float:
        """Thrust (N) that balances axial drag at a surge speed (m/s) through the water."""
        return float(-self.params["X_uu"] * speed * abs(speed))

    # ------------------------------------------------------------- expressions
    def _dynamics(self, x: ca.SX, u: ca.SX, vc: ca.SX, plant: ca.SX | None = None) -> ca.SX:
        """x_dot of the nominal model, or with ``plant`` of a perturbed plant (the plant
        vector of :mod:`auvctl.model.mismatch`)."""
        P = self.params

        def c(name: str) -> Any:  # a hydrodynamic coefficient, scaled in a perturbed plant
            g = None if plant is None else GROUP_OF.get(name)
            return P[name] if g is None else P[name] * plant[g]

        phi, theta, psi = x[3], x[4], x[5]
        nu = x[6:12]
        uu, vv, ww, p, q, r = (nu[i] for i in range(6))
        thrust, dr, ds = u[0], u[1], u[2]

        sphi, cphi = ca.sin(phi), ca.cos(phi)
        sth, cth = ca.sin(theta), ca.cos(theta)
        R = _rotation(sphi, cphi, sth, cth, ca.sin(psi), ca.cos(psi))
        T = _euler_rate(sphi, cphi, sth, cth)
        nu_c = R.T @ vc  # current in the body frame
        ur, vr, wr = uu - nu_c[0], vv - nu_c[1], ww - nu_c[2]

        m, xg, yg, zg = P["m"], P["x_G"], P["y_G"], P["z_G"]
        W, Bf = P["W"], P["B"]
        xb, yb, zb = P["x_B"], P["y_B"], P["z_B"]
        Ixx, Iyy, Izz = P["I_xx"], P["I_yy"], P["I_zz"]
        if plant is not None:
            km = plant[mm.K_MASS]
            # inertia only: weight and buoyancy are trimmed on the real vehicle, and their
            # difference is perturbed on its own (d_buoyancy)
            m, Ixx, Iyy, Izz = m * km, Ixx * km, Iyy * km, Izz * km
            Bf, zg = Bf + plant[mm.D_BUOYANCY], zg + plant[mm.D_ZG]

        # hydrostatics g(eta) moved to the right-hand side (Prestero eq. 3.x)
        hs = ca.vertcat(
            -(W - Bf) * sth,
            (W - Bf) * cth * sphi,
            (W - Bf) * cth * cphi,
            -(yg * W - yb * Bf) * cth * cphi - (zg * W - zb * Bf) * cth * sphi,
            -(zg * W - zb * Bf) * sth - (xg * W - xb * Bf) * cth * cphi,
            -(-xg * W + xb * Bf) * cth * sphi - (yg * W - yb * Bf) * sth,
        )
        # hydrodynamics on the relative velocity
        hyd = ca.vertcat(
            c("X_uu") * ur * ca.fabs(ur)
            + c("X_wq") * wr * q
            + c("X_qq") * q * q
            + c("X_vr") * vr * r
            + c("X_rr") * r * r,
            c("Y_vv") * vr * ca.fabs(vr)
            + c("Y_rr") * r * ca.fabs(r)
            + c("Y_ur") * ur * r
            + c("Y_wp") * wr * p
            + c("Y_pq") * p * q
            + c("Y_uv") * ur * vr
            + c("Y_uudr") * ur * ur * dr,
            c("Z_ww") * wr * ca.fabs(wr)
            + c("Z_qq") * q * ca.fabs(q)
            + c("Z_uq") * ur * q
            + c("Z_vp") * vr * p
            + c("Z_rp") * r * p
            + c("Z_uw") * ur * wr
            + c("Z_uuds") * ur * ur * ds,
            c("K_pp") * p * ca.fabs(p),
            c("M_ww") * wr * ca.fabs(wr)
            + c("M_qq") * q * ca.fabs(q)
            + c("M_uq") * ur * q
            + c("M_vp") * vr * p
            + c("M_rp") * r * p
            + c("M_uw") * ur * wr
            + c("M_uuds") * ur * ur * ds,
            c("N_vv") * vr * ca.fabs(vr)
            + c("N_rr") * r * ca.fabs(r)
            + c("N_ur") * ur * r
            + c("N_wp") * wr * p
            + c("N_pq") * p * q
            + c("N_uv") * ur * vr
            + c("N_uudr") * ur * ur * dr,
        )
        # propulsion: thrust along x_b, roll torque proportional to thrust
        prop = ca.vertcat(thrust, 0, 0, P["K_prop"] * thrust / P["X_prop"], 0, 0)
        # rigid-body Coriolis and centripetal terms (on the absolute velocity)
        crb = ca.vertcat(
            -m * (-vv * r + ww * q - xg * (q * q + r * r) + yg * p * q + zg * p * r),
            -m * (-ww * p + uu * r - yg * (r * r + p * p) + zg * q * r + xg * q * p),
            -m * (-uu * q + vv * p - zg * (p * p + q * q) + xg * r * p + yg * r * q),
            -(Izz - Iyy) * q * r - m * (yg * (-uu * q + vv * p) - zg * (-ww * p + uu * r)),
            -(Ixx - Izz) * r * p - m * (zg * (-vv * r + ww * q) - xg * (-uu * q + vv * p)),
            -(Iyy - Ixx) * p * q - m * (xg * (-ww * p + uu * r) - yg * (-vv * r + ww * q)),
        )
        M_RB, M_A = mass_matrices(P)
        omega = ca.vertcat(p, q, r)
        nu_c_dot = -ca.cross(omega, nu_c)  # body-frame rate of a current constant in NED
        acc_c = ca.DM(M_A) @ ca.vertcat(nu_c_dot, 0, 0, 0)
        if plant is not None:
            acc_c = plant[mm.K_ADDED] * acc_c
        rhs = hs + hyd + prop + crb + acc_c
        if plant is None:
            Minv = ca.DM(np.linalg.inv(M_RB + M_A))
        else:
            Minv = ca.reshape(plant[: mm.N_MINV], 6, 6).T  # row-major in the plant vector
        nu_dot = Minv @ rhs

        eta_dot = ca.vertcat(R @ nu[0:3], T @ nu[3:6])
        return ca.vertcat(eta_dot, nu_dot)

    def _rk4(self, x: ca.SX, u: ca.SX, vc: ca.SX, dt: ca.SX, plant: ca.SX | None = None) -> ca.SX:
        h = dt / self.n_substeps
        xk = x
        for _ in range(self.n_substeps):
            k1 = self._dynamics(xk, u, vc, plant)
            k2 = self._dynamics(xk + h / 2 * k1, u, vc, plant)
            k3 = self._dynamics(xk + h / 2 * k2, u, vc, plant)
            k4 = self._dynamics(xk + h * k3, u, vc, plant)
            xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return xk

    def _actuate(self, u_cmd: ca.SX, u_prev: ca.SX, dt: ca.SX) -> ca.SX:
        lo, hi = self.u_min, self.u_max
        u_sat = ca.fmin(ca.fmax(u_cmd, ca.DM(lo)), ca.DM(hi))
        rate = self.params["delta_rate_max"]
        if rate <= 0:
            return u_sat
        lim = rate * dt
        fins = u_prev[1:3] + ca.fmin(ca.fmax(u_sat[1:3] - u_prev[1:3], -lim), lim)
        return ca.vertcat(u_sat[0], fins)


def initial_state(
    x: float = 0.0, y: float = 0.0, z: float = 0.0, psi: float = 0.0, u0: float = 0.0
) -> np.ndarray:
    """A level state at position (m, NED), heading psi (rad) and surge speed u0 (m/s)."""
    s = np.zeros(NX)
    s[0:3] = (x, y, z)
    s[5] = psi
    s[6] = u0
    return s
