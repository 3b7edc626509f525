"""C-APF-TD3 baseline [24]: a kinematically constrained potential field (:mod:`.guidance`)
whose commands a TD3 policy corrects (:mod:`.wrapper`), trained with stable-baselines3
(:mod:`.train`) and run with numpy (:mod:`.controller`).  docs/capf_td3.md has every
assumption.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from auvctl.control.base import Controller, MethodUnavailable


def make_controller(weights: str | Path | None = None, **_: Any) -> Controller:
    """Registry factory: the shipped (or given) weights, else :class:`MethodUnavailable`."""
    from auvctl.baselines.capf_td3.controller import CAPFTD3Controller
    from auvctl.training.checkpoint import CheckpointError
    from auvctl.training.models import missing_weights, policy_path

    path = policy_path("capf-td3", weights)
    if not path.with_name(path.name + ".json").exists():
        raise MethodUnavailable(missing_weights("capf-td3", path))
    try:
        return CAPFTD3Controller(path)
    except CheckpointError as exc:
        raise MethodUnavailable(f"capf-td3 unavailable: {exc}") from None
