"""Numeric simulation of the shared model (compiled CasADi code, batched)."""

from auvctl.sim.codegen import STATUS_TEXT
from auvctl.sim.simulator import (
    STATUS_ATTITUDE,
    STATUS_BAD_INPUT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RUNAWAY,
    BatchStepper,
    HealthBounds,
    Simulator,
)

__all__ = [
    "STATUS_ATTITUDE",
    "STATUS_BAD_INPUT",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_RUNAWAY",
    "STATUS_TEXT",
    "BatchStepper",
    "HealthBounds",
    "Simulator",
]
