"""Tube-based robust MPC (``rmpc``) on the shared CasADi model, solved with OSQP.

The family of Heshmati-alamdari, Nikou and Dimarogonas (CDC 2019, arXiv:1908.10175):
a nominal MPC plans over a 10 s horizon on the model linearised along its previous plan
(shifted by one step; never along a fresh open-loop roll-out, which diverges because the
vehicle is open-loop unstable in pitch), and an ancillary LQR feedback keeps the real
state in a tube around the nominal one.  Obstacles, predicted at constant velocity,
become half-spaces tangent to their spheres inflated by the AUV radius, a margin and the
tube radius, with heavily penalised slacks.  See docs/rmpc.md for every choice.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np

from auvctl.baselines.rmpc.qp import LTVQP, NU, NX, STATE_BOUNDED, QPWeights
from auvctl.control.autopilot import Autopilot
from auvctl.control.base import Controller, input_to_action, present
from auvctl.control.lqr import dare_gain
from auvctl.model import AUVModel, initial_state
from auvctl.numerics import matvec, norm
from auvctl.sim.codegen import compiled_function
from auvctl.world.scenarios import Scenario, get_scenario

#: the scenario whose values the controller uses until ``reset`` gives it one
DEFAULT_SCENARIO = "static"


@dataclass(frozen=True)
class RMPCConfig:
    """Horizon, tube and tightening (SI units, rad)."""

    horizon: int = 25  # steps
    dt_mpc: float = 0.4  # s per step: 10 s look-ahead
    resolve_every: int = 2  # env steps between solves (ancillary feedback in between)
    max_obstacles: int = 4  # nearest detected obstacles given to the QP
    margin: float = 0.3  # m, extra clearance on top of the AUV radius
    tube_growth: float = 0.08  # m/s: tube radius grows with the disturbance bound ...
    tube_max: float = 1.0  # m: ... up to this
    speed: float = 1.5  # m/s reference speed along the line of sight
    fin_tighten: float = 0.1  # share of the fin range kept for the ancillary feedback
    thrust_tighten: float = 0.5  # N
    theta_max: float = math.radians(30.0)
    # plan state bounds (surge m/s, sway/heave m/s, roll/pitch/yaw rates rad/s): the model
    # stays where its 0.4 s RK4 step is accurate (the quadratic sway damping is stiff)
    surge_max: float = 2.6
    sway_max: float = 0.6
    rate_max: float = 0.6
    depth_margin: float = 1.5  # m from the top and bottom of the workspace
    weights: QPWeights = field(default_factory=QPWeights)
    # ancillary LQR: state weights (x, y, z m; phi, theta, psi rad; u, v, w m/s; p, q, r
    # rad/s) and input weights (thrust N, rudder rad, stern rad); designed on the model
    # linearised at cruise (``speed``, heading 0) at this depth, for the scenario's dt
    lqr_q: tuple[float, ...] = (1.0, 1.0, 2.0, 1.0, 2.0, 1.0, 0.5, 0.5, 0.5, 0.2, 0.2, 0.2)
    lqr_r: tuple[float, float, float] = (0.05, 20.0, 20.0)
    lqr_depth: float = 20.0  # m

    def __post_init__(self) -> None:
        if len(self.lqr_q) != NX or len(self.lqr_r) != NU:
            raise ValueError(f"lqr_q needs {NX} weights and lqr_r {NU}")
        if min(self.lqr_q) < 0 or min(self.lqr_r) <= 0:
            raise ValueError("lqr_q must be >= 0 and lqr_r > 0")


class RMPCController(Controller):
    """Nominal LTV-MPC + ancillary LQR, with counted fallbacks; acts on the world state."""

    name: ClassVar[str] = "rmpc"
    needs_weights: ClassVar[bool] = False

    def __init__(self, config: RMPCConfig | None = None, model: AUVModel | None = None) -> None:
        self.cfg = c = config or RMPCConfig()
        self.model = model or AUVModel()
        self.u_min, self.u_max = self.model.u_min, self.model.u_max
        self.u_trim = np.array([self.model.trim_thrust(c.speed), 0.0, 0.0])
        self.qp = LTVQP(c.horizon, c.max_obstacles, c.weights, self.u_trim)
        # all Jacobians of the horizon in one mapped call, compiled to C once and cached
        self.jac = compiled_function(self.model.step_jac.map(c.horizon))
        self.autopilot = Autopilot(self.model)
        self._gains: dict[float, np.ndarray] = {}
        d = self.u_max - self.u_min
        self.u_lo = self.u_min + np.array(
            [c.thrust_tighten, c.fin_tighten * d[1] / 2, c.fin_tighten * d[2] / 2]
        )
        self.u_hi = self.u_max - np.array(
            [c.thrust_tighten, c.fin_tighten * d[1] / 2, c.fin_tighten * d[2] / 2]
        )
        rate = self.model.params["delta_rate_max"]
        self.du_max = np.array([3.0 * c.dt_mpc, rate * c.dt_mpc, rate * c.dt_mpc])
        # bounds on (theta, u, v, w, p, q, r) of the plan, and the box linearisation points
        # are clipped into before the Jacobians are taken
        self.x_lo = np.array(
            [-c.theta_max, 0.0, -c.sway_max, -c.sway_max, -c.rate_max, -c.rate_max, -c.rate_max]
        )
        self.x_hi = -self.x_lo
        self.x_hi[1] = c.surge_max
        k = np.arange(1, c.horizon + 1)
        self.tube = np.minimum(c.tube_growth * k * c.dt_mpc, c.tube_max)
        self.timings: list[tuple[float, float, float]] = []
        self._use_scenario(get_scenario(DEFAULT_SCENARIO))
        self.reset(0, {})

    def _use_scenario(self, sc: Scenario) -> None:
        """Take the scenario's step, sensing range, vehicle radius and depth band, and the
        ancillary gain designed for its step."""
        self.dt, self.sense, self.auv_r, self.z_box = (
            sc.dt,
            sc.sensing_range,
            sc.auv_radius,
            sc.box.z,
        )
        if sc.dt not in self._gains:
            self._gains[sc.dt] = self._ancillary_gain(sc.dt)
        self.K = self._gains[sc.dt]

    def _ancillary_gain(self, dt: float) -> np.ndarray:
        """dlqr gain on the model linearised at cruise (heading 0) for a step of ``dt`` s."""
        c = self.cfg
        x0 = initial_state(z=c.lqr_depth, u0=c.speed)
        _, A, B = (np.asarray(m) for m in self.model.step_jac(x0, self.u_trim, np.zeros(3), dt))
        K = dare_gain(A, B, np.diag(c.lqr_q), np.diag(c.lqr_r))  # the same bits on every CPU
        return -K  # python-control: u = -K x; ours: u = u_bar + K (x - x_bar)

    # ----------------------------------------------------------------- API
    def reset(self, seed: int, world: dict[str, Any]) -> None:
        cfg = world.get("config")
        if cfg is not None:
            self._use_scenario(cfg.scenario)
        self.plan_x: np.ndarray | None = None
        self.plan_u: np.ndarray | None = None
        self.plan_age = 0  # env steps since the plan was made
        self.step_count = 0
        self.stats = {
            "solves": 0,
            "fallback_shifted": 0,
            "fallback_safe": 0,
            "slack_active": 0,
            "solve_failed": 0,
            "nonfinite_linearisation": 0,
        }
        self.autopilot.reset()
        self.qp.reset()

    def episode_stats(self) -> dict[str, float]:
        return dict(self.stats)

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        x = np.asarray(info["auv_state"], dtype=float)
        if self.step_count % self.cfg.resolve_every == 0:
            self._solve(x, info)
        self.step_count += 1
        u = self._ancillary(x, info)
        return input_to_action(u, self.u_min, self.u_max)

    # ---------------------------------------------------------------- core
    def _initial_plan(self, x: np.ndarray, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """A dynamically consistent first guess: the autopilot flying at the goal."""
        c = self.cfg
        X = np.zeros((c.horizon + 1, NX))
        U = np.zeros((c.horizon, NU))
        X[0] = x
        vc = np.asarray(info.get("current", np.zeros(3)))
        self.autopilot.reset()
        sub = max(1, round(c.dt_mpc / self.dt))  # the autopilot runs at the env rate
        xk = x.copy()
        for k in range(c.horizon):
            for _ in range(sub):
                d = info["goal"] - xk[:3]
                psi = math.atan2(d[1], d[0])
                gam = float(np.clip(math.atan2(-d[2], math.hypot(d[0], d[1])), -0.4, 0.4))
                uk = self.autopilot.command(xk, psi, gam, c.speed, c.dt_mpc / sub, vc)
                xk = np.asarray(self.model.step(xk, uk, vc, c.dt_mpc / sub)).ravel()
            U[k] = uk
            X[k + 1] = xk
        self.autopilot.reset()
        return X, U

    def _solve(self, x: np.ndarray, info: dict[str, Any]) -> None:
        c = self.cfg
        t0 = time.perf_counter()
        if self.plan_x is None:
            Xb, Ub = self._initial_plan(x, info)
        else:  # shift the previous plan by the time elapsed since it was made
            shift = max(1, round(self.plan_age * self.dt / c.dt_mpc))
            Xb = np.vstack([self.plan_x[shift:], np.repeat(self.plan_x[-1:], shift, axis=0)])
            Ub = np.vstack([self.plan_u[shift:], np.repeat(self.plan_u[-1:], shift, axis=0)])
            Xb = Xb[: c.horizon + 1]
            Ub = Ub[: c.horizon]
        Xb = Xb.copy()
        Xb[1:, STATE_BOUNDED] = np.clip(Xb[1:, STATE_BOUNDED], self.x_lo, self.x_hi)
        Xb[0] = x
        vc = np.asarray(info.get("current", np.zeros(3)), dtype=float)
        F, A, B = self.jac(Xb[:-1].T, Ub.T, ca.repmat(ca.DM(vc), 1, c.horizon), c.dt_mpc)
        F = np.asarray(F).T
        A = np.asarray(A).reshape(NX, c.horizon, NX).transpose(1, 0, 2)
        B = np.asarray(B).reshape(NX, c.horizon, NU).transpose(1, 0, 2)
        cst = F - np.einsum("kij,kj->ki", A, Xb[:-1]) - np.einsum("kij,kj->ki", B, Ub)
        t1 = time.perf_counter()
        x_ref = self._reference(x, info)
        normals, bounds = self._obstacle_rows(Xb, info)
        lo = np.full(c.horizon, self.z_box[0] + c.depth_margin) + self.tube
        hi = np.full(c.horizon, self.z_box[1] - c.depth_margin) - self.tube
        u_prev = np.asarray(info.get("applied_input", self.u_trim), dtype=float)
        # a linearisation through an exploded plan (huge or non-finite Jacobians) is never
        # handed to OSQP: it makes the ADMM iterates diverge
        finite = all(np.all(np.isfinite(a)) for a in (x, A, B, cst, normals)) and (
            float(np.max(np.abs(A))) < 1e4
        )
        if finite:
            self.qp.update(
                x,
                A,
                B,
                cst,
                x_ref,
                u_prev,
                self.u_lo,
                self.u_hi,
                self.du_max,
                normals,
                bounds,
                lo,
                hi,
                self.x_lo,
                self.x_hi,
            )
        t2 = time.perf_counter()
        if finite:
            ok, X, U, S, _ = self.qp.solve()
        else:  # a linearisation through a diverged plan is never handed to OSQP
            ok, X, U, S = False, None, None, np.zeros(0)
            self.stats["nonfinite_linearisation"] += 1
        t3 = time.perf_counter()
        self.timings.append((t1 - t0, t2 - t1, t3 - t2))
        self.stats["solves"] += 1
        if ok:
            self.plan_x, self.plan_u = X, U
            self.plan_age = 0
            if np.max(S, initial=0.0) > 1e-3:
                self.stats["slack_active"] += 1
        else:
            self.stats["solve_failed"] += 1
            # a failed ADMM run leaves diverged iterates (and can leave a stale factorisation)
            # behind as the warm start: start the next solve from a fresh workspace
            self.qp.reset()
            if self.plan_x is not None:
                self.stats["fallback_shifted"] += 1  # keep flying the previous plan

    def _reference(self, x: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Positions along the line of sight to the goal at the reference speed."""
        c = self.cfg
        ref = np.zeros((c.horizon + 1, NX))
        d = info["goal"] - x[:3]
        dist = norm(d)
        unit = d / max(dist, 1e-6)
        s = np.minimum(np.arange(c.horizon + 1) * c.dt_mpc * c.speed, dist)
        ref[:, 0:3] = x[:3] + s[:, None] * unit
        return ref

    def _obstacle_rows(self, Xb: np.ndarray, info: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
        """Half-spaces n . p_k >= b tangent to the inflated, predicted spheres."""
        c = self.cfg
        N, M = c.horizon, c.max_obstacles
        normals = np.zeros((N, M, 3))
        bounds = np.full((N, M), -np.inf)
        ob = present(info["obstacles"])
        if len(ob["radius"]) == 0:
            return normals, bounds
        pos = Xb[0, :3]
        clear = np.linalg.norm(ob["pos"] - pos, axis=1) - ob["radius"] - self.auv_r
        seen = np.flatnonzero(clear <= self.sense)
        seen = seen[np.argsort(clear[seen])][:M]
        t = np.arange(1, N + 1) * c.dt_mpc
        for j, o in enumerate(seen):
            p_obs = ob["pos"][o] + t[:, None] * ob["vel"][o]  # (N, 3)
            rel = Xb[1:, :3] - p_obs
            n = rel / np.maximum(np.linalg.norm(rel, axis=1, keepdims=True), 1e-6)
            normals[:, j] = n
            bounds[:, j] = (
                np.sum(n * p_obs, axis=1) + ob["radius"][o] + self.auv_r + c.margin + self.tube
            )
        return normals, bounds

    def _ancillary(self, x: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """u = u_bar(t) + K (x - x_bar(t)) along the nominal plan, errors in the heading frame."""
        c = self.cfg
        if self.plan_x is None:  # no plan at all: safe manoeuvre, slow and away from threats
            return self._safe(x, info)
        tau = self.plan_age * self.dt / c.dt_mpc
        k = min(int(tau), c.horizon - 1)
        f = min(tau - k, 1.0)
        xb = (1 - f) * self.plan_x[k] + f * self.plan_x[k + 1]
        ub = self.plan_u[k]
        e = x - xb
        psi = x[5]
        cp, sp_ = math.cos(psi), math.sin(psi)
        e[0], e[1] = cp * e[0] + sp_ * e[1], -sp_ * e[0] + cp * e[1]  # yaw-invariant frame
        e[5] = (e[5] + math.pi) % (2 * math.pi) - math.pi
        self.plan_age += 1
        if self.plan_age * self.dt > c.horizon * c.dt_mpc * 0.8:
            self.plan_x = None  # the plan ran out: replan from scratch next time
        return np.clip(ub + matvec(self.K, e), self.u_min, self.u_max)

    def _safe(self, x: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        self.stats["fallback_safe"] += 1  # counted per step flown this way
        ob = present(info["obstacles"])
        psi_d = float(x[5])
        if len(ob["radius"]):
            j = int(np.argmin(np.linalg.norm(ob["pos"] - x[:3], axis=1) - ob["radius"]))
            away = x[:3] - ob["pos"][j]
            psi_d = math.atan2(away[1], away[0])
        return self.autopilot.command(x, psi_d, 0.0, 0.8, self.dt, info.get("current"))
