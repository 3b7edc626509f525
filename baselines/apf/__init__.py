"""3-D artificial potential field with velocity-aware repulsion (``apf``; no learning).

The reference controller of the harness, and the potential-field part of C-APF-TD3.
"""

from auvctl.baselines.apf.controller import APFConfig, APFController, potential_direction

__all__ = ["APFConfig", "APFController", "make_controller", "potential_direction"]


def make_controller(**options):  # type: ignore[no-untyped-def]
    """Registry factory: ``APFController(APFConfig(**options))``."""
    return APFController(APFConfig(**options))
