"""Where trained weights live: the folder ``$AUVCTL_MODELS`` names; else the weights
installed with the package (``auvctl/models``: a wheel or ``pip install .`` ships every
method's chosen policy); else ``models/`` of the source tree (a clone, editable install:
with every training seed and curve)."""

from __future__ import annotations

import os
from pathlib import Path

#: the package's folder (src/auvctl in a clone, site-packages/auvctl when installed)
_PACKAGE = Path(__file__).resolve().parents[1]


def models_dir(package: Path = _PACKAGE) -> Path:
    """The folder of shipped weights: ``$AUVCTL_MODELS``, else ``package/models`` when it
    exists (an installed wheel), else the source tree's ``models/`` beside ``src/``."""
    env = os.environ.get("AUVCTL_MODELS")
    if env:
        return Path(env)
    installed = package / "models"
    if installed.is_dir():
        return installed
    return package.parents[1] / "models"


def missing_weights(method: str, path: Path) -> str:
    """The one line saying that ``method``'s weights are not at ``path`` (a stem) and how
    to get them."""
    return (
        f"{method} unavailable: no trained weights at {path}.json (set AUVCTL_MODELS to a "
        "folder of shipped weights, e.g. the models/ folder of a clone of auvctl, or train "
        f"them with `auvctl train {method}`)"
    )


def policy_path(method: str, weights: str | Path | None = None) -> Path:
    """The checkpoint stem of ``method``'s policy (``weights`` overrides)."""
    return Path(weights) if weights else models_dir() / method / "policy"


def seed_policy_path(method: str, seed: int, models: Path | None = None) -> Path:
    """The checkpoint stem of training seed ``seed``'s own policy of ``method``
    (``models/METHOD/seeds/seedS/policy``, written by ``auvctl ship``; in a clone only)."""
    return (models or models_dir()) / method / "seeds" / f"seed{seed}" / "policy"
