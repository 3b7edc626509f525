"""C-APF: the potential field of ``apf`` with the AUV's kinematic constraints.

Li and Yu (Ocean Engineering 315, 2025, 119886; only the abstract was reachable) build an
approximate path with an artificial potential field constrained by the vehicle's
kinematics, then train TD3 guided by it.  Here the constraints are the REMUS 100's: the
commanded heading turns at most ``turn_rate_max`` (its steady turn rate at full rudder is
about 11 deg/s, docs/model.md) and the flight-path angle stays within ``gamma_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvctl.baselines.apf.controller import APFConfig, ground_velocity, potential_direction


@dataclass(frozen=True)
class CAPFConfig:
    """Kinematic limits of the constrained field (rad/s, rad)."""

    turn_rate_max: float = math.radians(9.0)
    gamma_max: float = math.radians(20.0)
    apf: APFConfig = field(default_factory=APFConfig)


class CAPFGuidance:
    """Heading and flight-path commands that follow the field within the kinematic limits."""

    def __init__(self, config: CAPFConfig | None = None) -> None:
        self.cfg = config or CAPFConfig()
        self.psi: float | None = None

    def reset(self) -> None:
        self.psi = None

    def command(
        self,
        info: dict[str, Any],
        dt: float,
        sense: float,
        auv_r: float,
        z_bounds: tuple[float, float],
    ) -> tuple[float, float]:
        """(psi_cmd, gamma_cmd) in rad for the world state ``info``."""
        x = info["auv_state"]
        pos = x[:3]
        ob = info["obstacles"]
        d = np.linalg.norm(ob["pos"] - pos, axis=1) if len(ob["radius"]) else np.zeros(0)
        clear = d - ob["radius"] - auv_r
        seen = clear <= sense
        direction = potential_direction(
            pos,
            ground_velocity(x),
            info["goal"],
            ob["pos"][seen],
            ob["vel"][seen],
            clear[seen],
            z_bounds,
            self.cfg.apf,
        )
        psi_field = math.atan2(direction[1], direction[0])
        if self.psi is None:
            self.psi = float(x[5])
        err = (psi_field - self.psi + math.pi) % (2 * math.pi) - math.pi
        step = self.cfg.turn_rate_max * dt
        self.psi = self.psi + float(np.clip(err, -step, step))
        gamma = math.asin(float(np.clip(-direction[2], -1.0, 1.0)))
        return self.psi, float(np.clip(gamma, -self.cfg.gamma_max, self.cfg.gamma_max))
