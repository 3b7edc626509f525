"""A 3-D artificial potential field (Khatib 1986) with velocity-aware repulsion.

Guidance: the desired direction is the unit attraction towards the goal plus, for every
detected obstacle, a repulsion away from where it will be closest to the AUV (constant-
velocity prediction over a short look-ahead) with a tangential part that steers around it
instead of stopping in front of it; the workspace's top and bottom repel too.  The
direction gives a heading, a flight-path angle (limited) and a speed, tracked by the LQR
autopilots of :mod:`auvctl.control.autopilot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from auvctl.control.autopilot import Autopilot
from auvctl.control.base import Controller, input_to_action
from auvctl.model.remus100 import rotation_matrix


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
    dist = float(np.linalg.norm(to_goal))
    force = to_goal / max(dist, 1e-6)
    for p, v, c in zip(obs_pos, obs_vel, obs_clear, strict=True):
        r = p - pos
        rv = v - vel
        v2 = float(rv @ rv)
        tau = 0.0 if v2 < 1e-9 else float(np.clip(-(r @ rv) / v2, 0.0, cfg.look_ahead))
        r_pred = r + rv * tau  # obstacle relative to the AUV at the closest approach
        d_now = float(np.linalg.norm(r))
        gap = min(c, c + float(np.linalg.norm(r_pred)) - d_now)  # predicted clearance
        if gap >= cfg.influence:
            continue
        gap = max(gap, 0.05)
        away = -r_pred / max(float(np.linalg.norm(r_pred)), 1e-6)
        mag = cfg.k_rep * (1.0 / gap - 1.0 / cfg.influence)
        # tangential: the component of the goal direction perpendicular to `away`
        tan = force - away * float(force @ away)
        tn = float(np.linalg.norm(tan))
        if tn < 1e-6:  # head-on: pick a side (horizontal, starboard)
            tan = np.array([-away[1], away[0], 0.0])
            tn = float(np.linalg.norm(tan)) or 1.0
        force = force + mag * (away + cfg.k_tan * tan / tn)
    top, bottom = z_bounds
    if pos[2] - top < cfg.wall_influence:
        force[2] += 2.0 * (cfg.wall_influence - (pos[2] - top)) / cfg.wall_influence
    if bottom - pos[2] < cfg.wall_influence:
        force[2] -= 2.0 * (cfg.wall_influence - (bottom - pos[2])) / cfg.wall_influence
    n = float(np.linalg.norm(force))
    return force / n if n > 1e-9 else to_goal / max(dist, 1e-6)


class APFController(Controller):
    """``apf``: potential-field guidance + LQR autopilots, acting on the world state."""

    name: ClassVar[str] = "apf"
    needs_weights: ClassVar[bool] = False

    def __init__(self, config: APFConfig | None = None) -> None:
        self.cfg = config or APFConfig()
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
        ob = info["obstacles"]
        d = np.linalg.norm(ob["pos"] - pos, axis=1) if len(ob["radius"]) else np.zeros(0)
        clear = d - ob["radius"] - self.auv_r
        seen = clear <= self.sense  # only what the sensor detects
        vel = ground_velocity(x)
        direction = potential_direction(
            pos,
            vel,
            info["goal"],
            ob["pos"][seen],
            ob["vel"][seen],
            clear[seen],
            self.z_bounds,
            self.cfg,
        )
        psi_d = math.atan2(direction[1], direction[0])
        gamma_d = float(
            np.clip(
                math.asin(float(np.clip(-direction[2], -1, 1))),
                -self.cfg.gamma_max,
                self.cfg.gamma_max,
            )
        )
        dist = float(np.linalg.norm(info["goal"] - pos))
        speed = self.cfg.cruise_speed * min(1.0, dist / self.cfg.slow_radius)
        speed = max(speed, self.cfg.min_speed)
        u = self.autopilot.command(x, psi_d, gamma_d, speed, self.dt, info.get("current"))
        return input_to_action(u, self.autopilot.u_min, self.autopilot.u_max)


def ground_velocity(x: np.ndarray) -> np.ndarray:
    """Velocity over ground (NED, m/s) of state x: R_b^n [u, v, w]."""
    return rotation_matrix(x[3], x[4], x[5]) @ x[6:9]
