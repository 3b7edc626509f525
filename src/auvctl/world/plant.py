"""How far an episode's plant departs from the nominal model (a scenario setting).

The perturbed dynamics and the per-episode draw are :mod:`auvctl.model.mismatch`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PlantMismatch:
    """Relative level of the plant's parameter errors (0: the nominal model)."""

    level: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.level) and 0.0 <= self.level <= 0.9):
            raise ValueError("plant mismatch level must be between 0 and 0.9 (relative)")

    @property
    def active(self) -> bool:
        return self.level > 0
