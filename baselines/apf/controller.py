"""A 3-D artificial potential field (Khatib 1986) with velocity-aware repulsion.

Guidance: the desired direction is the unit attraction towards the goal plus, for every
detected obstacle, a repulsion away from where it will be closest to the AUV (constant-
velocity prediction over a short look-ahead) with a tangential part that steers around it
instead of stopping in front of it; the workspace's top and bottom repel too.  The
direction gives a heading, a flight-path angle (limited) and a speed, tracked by the LQR
autopilots of :mod:`auvctl.control.autopilot`.

:func:`field_direction` is the compiled form used at run time (sensing, ground velocity
and the field in one numba call, ~1 us); :func:`potential_direction` is the numpy form it
is tested against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from auvctl.control.autopilot import Autopilot
from auvctl.control.base import Controller, present
from auvctl.kernels import HAVE_NUMBA, njit
from auvctl.model.remus100 import rotation_matrix
from auvctl.numerics import dot, matvec, norm


@dataclass(frozen=True)
class APFConfig:
    """Potential-field parameters (m, s, m/s, rad)."""

    influence: float = 12.0  # m: obstacles closer (surface clearance) than this repel
    k_rep: float = 6.0  # repulsion gain
    k_tan: float = 1.0  # tangential share of the repulsion (steer around, not back)
    look_ahead: float = 8.0  # s: predict obstacles at most this far ahead
    wall_influence: float = 4.0  # m from the top and bottom of the workspace
    gamma_max: float = math.radians(25.0)  # flight-path angle limit
    cruise_speed: float = 1.5  # m/s through the water
    slow_radius: float = 6.0  # m: slow down inside this distance to the goal
    min_speed: float = 1.0  # m/s: keeps fin authority (lift ~ u^2) for the last turns


def potential_direction(
    pos: np.ndarray,
    vel: np.ndarray,
    goal: np.ndarray,
    obs_pos: np.ndarray,
    obs_vel: np.ndarray,
    obs_clear: np.ndarray,
    z_bounds: tuple[float, float],
    cfg: APFConfig,
) -> np.ndarray:
    """Desired unit direction (NED) at ``pos`` with ground velocity ``vel``.

    ``obs_*`` hold the detected obstacles (positions, velocities, surface clearances)."""
    to_goal = goal - pos
    dist = norm(to_goal)
    force = to_goal / max(dist, 1e-6)
    for p, v, c in zip(obs_pos, obs_vel, obs_clear, strict=True):
        r = p - pos
        rv = v - vel
        v2 = dot(rv, rv)
        tau = 0.0 if v2 < 1e-9 else float(np.clip(-dot(r, rv) / v2, 0.0, cfg.look_ahead))
        r_pred = r + rv * tau  # obstacle relative to the AUV at the closest approach
        d_now = norm(r)
        gap = min(c, c + norm(r_pred) - d_now)  # predicted clearance
        if gap >= cfg.influence:
            continue
        gap = max(gap, 0.05)
        away = -r_pred / max(norm(r_pred), 1e-6)
        mag = cfg.k_rep * (1.0 / gap - 1.0 / cfg.influence)
        # tangential: the component of the goal direction perpendicular to `away`
        tan = force - away * dot(force, away)
        tn = norm(tan)
        if tn < 1e-6:  # head-on: pick a side (horizontal, starboard)
            tan = np.array([-away[1], away[0], 0.0])
            tn = norm(tan) or 1.0
        force = force + mag * (away + cfg.k_tan * tan / tn)
    top, bottom = z_bounds
    if pos[2] - top < cfg.wall_influence:
        force[2] += 2.0 * (cfg.wall_influence - (pos[2] - top)) / cfg.wall_influence
    if bottom - pos[2] < cfg.wall_influence:
        force[2] -= 2.0 * (cfg.wall_influence - (bottom - pos[2])) / cfg.wall_influence
    n = norm(force)
    return force / n if n > 1e-9 else to_goal / max(dist, 1e-6)


def field_params(cfg: APFConfig) -> np.ndarray:
    """The parameter vector of :func:`field_direction`."""
    return np.array([cfg.influence, cfg.k_rep, cfg.k_tan, cfg.look_ahead, cfg.wall_influence])


@njit(cache=True)
def field_direction(  # type: ignore[no-untyped-def]
    x, goal, ob_pos, ob_vel, ob_rad, sense, auv_r, z_top, z_bottom, par, out
):
    """:func:`potential_direction` for state ``x`` (12,) in one call: the obstacles whose
    surface clearance is within ``sense`` (m) repel; ``par`` from :func:`field_params`."""
    influence, k_rep, k_tan, look, wall = par[0], par[1], par[2], par[3], par[4]
    px, py, pz = x[0], x[1], x[2]
    # ground velocity R_b^n [u, v, w]
    cphi, sphi = math.cos(x[3]), math.sin(x[3])
    cth, sth = math.cos(x[4]), math.sin(x[4])
    cps, sps = math.cos(x[5]), math.sin(x[5])
    u, v, w = x[6], x[7], x[8]
    vx = cps * cth * u + (-sps * cphi + cps * sth * sphi) * v + (sps * sphi + cps * cphi * sth) * w
    vy = sps * cth * u + (cps * cphi + sphi * sth * sps) * v + (-cps * sphi + sth * sps * cphi) * w
    vz = -sth * u + cth * sphi * v + cth * cphi * w
    gx, gy, gz = goal[0] - px, goal[1] - py, goal[2] - pz
    dist = math.sqrt(gx * gx + gy * gy + gz * gz)
    fx, fy, fz = gx / max(dist, 1e-6), gy / max(dist, 1e-6), gz / max(dist, 1e-6)
    for k in range(ob_rad.shape[0]):
        rx, ry, rz = ob_pos[k, 0] - px, ob_pos[k, 1] - py, ob_pos[k, 2] - pz
        d_now = math.sqrt(rx * rx + ry * ry + rz * rz)
        c = d_now - ob_rad[k] - auv_r
        if c > sense:  # not detected
            continue
        wx, wy, wz = ob_vel[k, 0] - vx, ob_vel[k, 1] - vy, ob_vel[k, 2] - vz
        v2 = wx * wx + wy * wy + wz * wz
        tau = 0.0
        if v2 >= 1e-9:
            tau = min(max(-(rx * wx + ry * wy + rz * wz) / v2, 0.0), look)
        qx, qy, qz = rx + wx * tau, ry + wy * tau, rz + wz * tau
        dq = math.sqrt(qx * qx + qy * qy + qz * qz)
        gap = min(c, c + dq - d_now)
        if gap >= influence:
            continue
        gap = max(gap, 0.05)
        inv = 1.0 / max(dq, 1e-6)
        ax, ay, az = -qx * inv, -qy * inv, -qz * inv
        mag = k_rep * (1.0 / gap - 1.0 / influence)
        fa = fx * ax + fy * ay + fz * az
        tx, ty, tz = fx - ax * fa, fy - ay * fa, fz - az * fa
        tn = math.sqrt(tx * tx + ty * ty + tz * tz)
        if tn < 1e-6:  # head-on: pick a side (horizontal, starboard)
            tx, ty, tz = -ay, ax, 0.0
            tn = math.sqrt(tx * tx + ty * ty)
            if tn == 0.0:
                tn = 1.0
        fx += mag * (ax + k_tan * tx / tn)
        fy += mag * (ay + k_tan * ty / tn)
        fz += mag * (az + k_tan * tz / tn)
    if pz - z_top < wall:
        fz += 2.0 * (wall - (pz - z_top)) / wall
    if z_bottom - pz < wall:
        fz -= 2.0 * (wall - (z_bottom - pz)) / wall
    n = math.sqrt(fx * fx + fy * fy + fz * fz)
    if n > 1e-9:
        out[0], out[1], out[2] = fx / n, fy / n, fz / n
    else:
        m = max(dist, 1e-6)
        out[0], out[1], out[2] = gx / m, gy / m, gz / m
    return out


def sensed_direction(
    x: np.ndarray,
    info: dict[str, Any],
    sense: float,
    auv_r: float,
    z_bounds: tuple[float, float],
    cfg: APFConfig,
    par: np.ndarray | None = None,
) -> np.ndarray:
    """The field's unit direction (NED) for the world state ``info`` and AUV state ``x``,
    from the obstacles the sensor detects (surface clearance <= ``sense`` m)."""
    ob = present(info["obstacles"])
    if HAVE_NUMBA:
        return field_direction(
            np.asarray(x, dtype=np.float64), np.asarray(info["goal"], dtype=np.float64),
            np.asarray(ob["pos"], dtype=np.float64).reshape(-1, 3),
            np.asarray(ob["vel"], dtype=np.float64).reshape(-1, 3),
            np.asarray(ob["radius"], dtype=np.float64), float(sense), float(auv_r),
            float(z_bounds[0]), float(z_bounds[1]),
            field_params(cfg) if par is None else par, np.empty(3),
        )  # fmt: skip
    pos = x[:3]
    d = np.linalg.norm(ob["pos"] - pos, axis=1) if len(ob["radius"]) else np.zeros(0)
    clear = d - ob["radius"] - auv_r
    seen = clear <= sense
    return potential_direction(
        pos,
        ground_velocity(x),
        info["goal"],
        ob["pos"][seen],
        ob["vel"][seen],
        clear[seen],
        z_bounds,
        cfg,
    )


class APFController(Controller):
    """``apf``: potential-field guidance + LQR autopilots, acting on the world state."""

    name: ClassVar[str] = "apf"
    needs_weights: ClassVar[bool] = False

    def __init__(self, config: APFConfig | None = None) -> None:
        self.cfg = config or APFConfig()
        self._par = field_params(self.cfg)
        self.autopilot = Autopilot()
        self.dt = 0.1
        self.sense = 20.0
        self.auv_r = 0.8
        self.z_bounds = (2.0, 50.0)

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        cfg = world.get("config")
        if cfg is not None:
            sc = cfg.scenario
            self.dt, self.sense, self.auv_r = sc.dt, sc.sensing_range, sc.auv_radius
            self.z_bounds = sc.box.z
        self.autopilot.reset()

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        x = info["auv_state"]
        pos = x[:3]
        direction = sensed_direction(
            x, info, self.sense, self.auv_r, self.z_bounds, self.cfg, self._par
        )
        psi_d = math.atan2(direction[1], direction[0])
        gamma_d = float(
            np.clip(
                math.asin(float(np.clip(-direction[2], -1, 1))),
                -self.cfg.gamma_max,
                self.cfg.gamma_max,
            )
        )
        dist = norm(info["goal"] - pos)
        speed = self.cfg.cruise_speed * min(1.0, dist / self.cfg.slow_radius)
        speed = max(speed, self.cfg.min_speed)
        return self.autopilot.action(x, psi_d, gamma_d, speed, self.dt, info.get("current"))


def ground_velocity(x: np.ndarray) -> np.ndarray:
    """Velocity over ground (NED, m/s) of state x: R_b^n [u, v, w]."""
    return matvec(rotation_matrix(x[3], x[4], x[5]), x[6:9])
