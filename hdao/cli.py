"""The HDAO family's entry for ``auvctl train`` (:mod:`auvctl.commands.train`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.hdao.config import METHOD_CONFIGS, TrainConfig
from auvctl.hdao.trainer import Trainer
from auvctl.training.runlog import with_overrides


def build_trainer(
    method: str,
    seed: int,
    scenarios: tuple[str, ...],
    steps: int | None,
    out: Path,
    log: Callable[[str], None],
    overrides: dict[str, Any] | None = None,
) -> Trainer:
    """The trainer of ``method`` (``ppo``, ``hdao``, ``hdao-co``, ``hdao-dcpa``, ``hdao-tcpa``)."""
    base = with_overrides(METHOD_CONFIGS[method].as_dict(), overrides)
    cfg = dataclasses.replace(TrainConfig.from_dict(base), seed=seed, scenarios=scenarios)
    if steps is not None:
        cfg = dataclasses.replace(cfg, total_steps=steps)
    return Trainer(cfg, out, log=log)
