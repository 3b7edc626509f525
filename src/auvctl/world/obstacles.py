"""Spherical obstacles with seeded motion laws, batched over environments.

Each environment holds up to ``k_max`` spheres (inactive slots are parked far away).
Motion: constant speed along a heading and an elevation angle that random-walk
(``heading += sigma_h sqrt(dt) xi``, ``elev`` clipped to +-``elev_max``), reflected
specularly at the workspace walls (the sphere, not its centre, touches the wall), so
obstacles stay in the workspace.  Noise is counter-based (:mod:`auvctl.world.noise`): an
episode moves the same alone or in a batch.  The loop runs compiled
(:func:`auvctl.kernels.obstacles_step`).
"""

from __future__ import annotations

import numpy as np

from auvctl.world.geometry import Box

PARKED = 1.0e6  # m: position of inactive slots (never detected, never hit)


class ObstacleField:
    """Obstacle state for N environments: positions (N, K, 3) NED m, velocities (N, K, 3)
    m/s, radii (N, K) m, ``active`` (N, K)."""

    #: arrays a snapshot restores (``AUVAvoidCore.snapshot``), and arrays it only checks
    STATE = (
        "pos",
        "vel",
        "radius",
        "active",
        "count",
        "speed",
        "heading",
        "elev",
        "sigma_h",
        "sigma_e",
        "elev_max",
        "key",
        "step_count",
    )
    #: pursuit state, in a snapshot only where an episode can have pursuers
    PURSUIT = ("pursue", "turn_rate", "pursuit_range")
    CONSTANTS = ("_lo", "_hi")

    def __init__(self, n: int, k_max: int, box: Box, pursuit: bool = False) -> None:
        self.n, self.k, self.box = n, k_max, box
        self._lo, self._hi = box.lo, box.hi
        self.pos = np.full((n, k_max, 3), PARKED)
        self.vel = np.zeros((n, k_max, 3))
        self.radius = np.zeros((n, k_max))
        self.active = np.zeros((n, k_max), dtype=bool)
        self.count = np.zeros(n, dtype=np.int64)  # active slots are the first count[i]
        self.speed = np.zeros((n, k_max))
        self.heading = np.zeros((n, k_max))
        self.elev = np.zeros((n, k_max))
        self.sigma_h = np.zeros((n, 1))  # rad / sqrt(s)
        self.sigma_e = np.zeros((n, 1))
        self.elev_max = np.zeros((n, 1))
        self.key = np.zeros(n, dtype=np.uint64)
        self.step_count = np.zeros(n, dtype=np.int64)
        self.pursue = np.zeros((n, k_max), dtype=bool)  # steers toward the vehicle
        self.turn_rate = np.zeros((n, 1))  # rad/s
        self.pursuit_range = np.zeros((n, 1))  # m
        self._target = np.zeros((n, 3))
        self.pursuit = pursuit
        if pursuit:  # the pursuit state goes into snapshots too
            self.STATE = ObstacleField.STATE + ObstacleField.PURSUIT

    def set_env(
        self,
        i: int,
        pos: np.ndarray,
        radius: np.ndarray,
        speed: np.ndarray,
        heading: np.ndarray,
        elev: np.ndarray,
        sigma_h: float,
        sigma_e: float,
        elev_max: float,
        key: int,
        pursue: np.ndarray | None = None,
        turn_rate: float = 0.0,
        pursuit_range: float = 0.0,
    ) -> None:
        """Install environment i's obstacles (arrays of length m <= k_max); ``pursue``
        marks the pursuers, which turn at ``turn_rate`` rad/s toward the vehicle once it
        is within ``pursuit_range`` m."""
        m = len(radius)
        if m > self.k:
            raise ValueError(f"{m} obstacles exceed the {self.k} obstacle slots")
        self.pos[i] = PARKED
        self.vel[i] = 0.0
        self.radius[i] = 0.0
        self.active[i] = False
        self.speed[i] = 0.0
        self.heading[i] = 0.0
        self.elev[i] = 0.0
        self.pos[i, :m] = pos
        self.radius[i, :m] = radius
        self.active[i, :m] = True
        self.count[i] = m
        self.speed[i, :m] = speed
        self.heading[i, :m] = heading
        self.elev[i, :m] = elev
        self.sigma_h[i], self.sigma_e[i], self.elev_max[i] = sigma_h, sigma_e, elev_max
        self.key[i] = np.uint64(key)
        self.step_count[i] = 0
        self.pursue[i] = False
        if pursue is not None:
            if pursue.any() and not self.pursuit:
                raise ValueError("pursuers need an ObstacleField made with pursuit=True")
            self.pursue[i, :m] = pursue
        self.turn_rate[i], self.pursuit_range[i] = turn_rate, pursuit_range
        self._update_velocity()

    def _update_velocity(self) -> None:
        """Velocities from speed, heading and elevation (after installing obstacles)."""
        ce = np.cos(self.elev)
        self.vel[..., 0] = self.speed * ce * np.cos(self.heading)
        self.vel[..., 1] = self.speed * ce * np.sin(self.heading)
        self.vel[..., 2] = self.speed * np.sin(self.elev)

    def step(self, dt: float, target: np.ndarray | None = None) -> None:
        """Advance every obstacle by ``dt`` seconds (compiled kernel); pursuers steer
        toward ``target`` (N, 3), the vehicles' positions (NED m)."""
        from auvctl.kernels import obstacles_step

        if target is not None:
            np.copyto(self._target, target)
        elif self.pursuit:
            raise ValueError("obstacles with pursuers step toward a target: pass the vehicles")
        obstacles_step(
            self.pos,
            self.vel,
            self.radius,
            self.active,
            self.speed,
            self.heading,
            self.elev,
            self.sigma_h,
            self.sigma_e,
            self.elev_max,
            self.key,
            self.step_count,
            self._lo,
            self._hi,
            float(dt),
            self.pursue,
            self.turn_rate,
            self.pursuit_range,
            self._target,
        )
