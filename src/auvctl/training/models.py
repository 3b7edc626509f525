"""Where trained weights live: ``models/<method>/policy.{json,safetensors}`` in the
repository (editable installs), or the folder ``$AUVCTL_MODELS`` names."""

from __future__ import annotations

import os
from pathlib import Path


def models_dir() -> Path:
    """The folder of shipped weights (``$AUVCTL_MODELS`` overrides the repository's)."""
    env = os.environ.get("AUVCTL_MODELS")
    return Path(env) if env else Path(__file__).resolve().parents[3] / "models"


def policy_path(method: str, weights: str | Path | None = None) -> Path:
    """The checkpoint stem of ``method``'s policy (``weights`` overrides)."""
    return Path(weights) if weights else models_dir() / method / "policy"


def seed_policy_path(method: str, seed: int, models: Path | None = None) -> Path:
    """The checkpoint stem of training seed ``seed``'s own policy of ``method``
    (``models/METHOD/seeds/seedS/policy``, written by ``auvctl ship``)."""
    return (models or models_dir()) / method / "seeds" / f"seed{seed}" / "policy"
