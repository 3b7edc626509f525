"""The HDAO family's entry for ``auvctl train`` (:mod:`auvctl.commands.train`)."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from pathlib import Path

from auvctl.hdao.config import METHOD_CONFIGS
from auvctl.hdao.trainer import Trainer


def build_trainer(
    method: str,
    seed: int,
    scenarios: tuple[str, ...],
    steps: int | None,
    out: Path,
    log: Callable[[str], None],
) -> Trainer:
    """The trainer of ``method`` (``ppo``, ``hdao``, ``hdao-co``, ``hdao-dcpa``, ``hdao-tcpa``)."""
    cfg = dataclasses.replace(METHOD_CONFIGS[method], seed=seed, scenarios=scenarios)
    if steps is not None:
        cfg = dataclasses.replace(cfg, total_steps=steps)
    return Trainer(cfg, out, log=log)
