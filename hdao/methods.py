"""Registry factories of the learned methods (``ppo`` now; the HDAO family follows).

Weights ship under ``models/<method>/policy.{json,safetensors}`` in the repository, or
wherever ``weights=`` (``--method-option`` in a later step) points.  Missing weights make
the method unavailable with a one-line reason, and ``auvctl compare`` runs the rest.
"""

from __future__ import annotations

import os
from pathlib import Path

from auvctl.control.base import Controller, MethodUnavailable
from auvctl.hdao.policy import PolicyController
from auvctl.training.checkpoint import CheckpointError

#: the repository's models/ folder (editable installs); ``$AUVCTL_MODELS`` overrides
MODELS = Path(os.environ.get("AUVCTL_MODELS", Path(__file__).resolve().parents[1] / "models"))


def _load(method: str, weights: str | Path | None) -> Controller:
    path = Path(weights) if weights else MODELS / method / "policy"
    if not path.with_name(path.name + ".json").exists():
        raise MethodUnavailable(
            f"{method} unavailable: no trained weights at {path}.json "
            f"(train them with `auvctl train {method}`)"
        )
    try:
        ctrl = PolicyController(path)
    except CheckpointError as exc:
        raise MethodUnavailable(f"{method} unavailable: {exc}") from None
    ctrl.name = method  # type: ignore[misc]
    return ctrl


def make_ppo(weights: str | Path | None = None) -> Controller:
    """The flat PPO baseline with its shipped (or given) weights."""
    return _load("ppo", weights)
