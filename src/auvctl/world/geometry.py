"""The mission box (workspace) in local NED metres."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """Axis-aligned workspace, NED (m): north x, east y, depth z (positive down)."""

    x: tuple[float, float] = (-60.0, 60.0)
    y: tuple[float, float] = (-60.0, 60.0)
    z: tuple[float, float] = (2.0, 50.0)

    def __post_init__(self) -> None:
        for name in ("x", "y", "z"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"Box.{name} needs lower < upper, got {lo, hi}")

    @property
    def lo(self) -> np.ndarray:
        return np.array([self.x[0], self.y[0], self.z[0]])

    @property
    def hi(self) -> np.ndarray:
        return np.array([self.x[1], self.y[1], self.z[1]])

    @property
    def half_size(self) -> np.ndarray:
        return (self.hi - self.lo) / 2

    @property
    def centre(self) -> np.ndarray:
        return (self.hi + self.lo) / 2

    def contains(self, pos: np.ndarray) -> np.ndarray:
        """True where ``pos`` (..., 3) lies inside the box (boundary included)."""
        return np.all((pos >= self.lo) & (pos <= self.hi), axis=-1)
