"""The gymnasium environment every controller faces (``auvctl/AUVAvoid-v0``)."""

from auvctl.env.config import EnvConfig, ObservationConfig, RewardConfig, make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.layout import OUTCOMES, REWARD_TERMS, observation_size

__all__ = [
    "OUTCOMES",
    "REWARD_TERMS",
    "AUVAvoidCore",
    "EnvConfig",
    "ObservationConfig",
    "RewardConfig",
    "make_config",
    "observation_size",
]
