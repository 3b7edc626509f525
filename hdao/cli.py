"""The HDAO family's entry for ``auvctl train`` (:mod:`auvctl.commands.train`)."""

from __future__ import annotations

from auvctl.hdao.config import METHOD_CONFIGS, TrainConfig
from auvctl.hdao.trainer import PPOTrainer

#: the trainer ``auvctl train`` builds for every method of the family
TRAINER = PPOTrainer


def default_config(method: str) -> TrainConfig:
    """The configuration of ``method`` (``ppo``, ``hdao``, ``hdao-co``, ``hdao-dcpa``,
    ``hdao-tcpa``, ``hdao-paper``, ``hdao-dr``) before ``--set``."""
    return METHOD_CONFIGS[method]
