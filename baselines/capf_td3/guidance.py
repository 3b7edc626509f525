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

from auvctl.baselines.apf.controller import APFConfig, field_params, sensed_direction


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
        self._par = field_params(self.cfg.apf)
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
        direction = sensed_direction(x, info, sense, auv_r, z_bounds, self.cfg.apf, self._par)
        psi_field = math.atan2(direction[1], direction[0])
        if self.psi is None:
            self.psi = float(x[5])
        err = (psi_field - self.psi + math.pi) % (2 * math.pi) - math.pi
        step = self.cfg.turn_rate_max * dt
        self.psi = self.psi + min(max(err, -step), step)
        gamma = math.asin(min(max(-float(direction[2]), -1.0), 1.0))
        g_max = self.cfg.gamma_max
        return self.psi, min(max(gamma, -g_max), g_max)
