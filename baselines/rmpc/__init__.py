"""Tube-based robust MPC baseline on the shared CasADi model (``auvctl.baselines.rmpc``)."""

from auvctl.baselines.rmpc.controller import RMPCConfig, RMPCController

__all__ = ["RMPCConfig", "RMPCController", "make_controller"]


def make_controller(**options):  # type: ignore[no-untyped-def]
    """Registry factory: ``RMPCController(RMPCConfig(**options))``."""
    return RMPCController(RMPCConfig(**options))
