"""The gymnasium environment every controller faces (``auvctl/AUVAvoid-v0``)."""

from auvctl.env.config import EnvConfig, ObservationConfig, RewardConfig, make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.layout import OUTCOMES, REWARD_TERMS, observation_size
from auvctl.env.vector import AUVAvoidVectorEnv, make_sb3_vec_env

__all__ = [
    "OUTCOMES",
    "REWARD_TERMS",
    "AUVAvoidCore",
    "AUVAvoidVectorEnv",
    "EnvConfig",
    "ObservationConfig",
    "RewardConfig",
    "make_config",
    "make_sb3_vec_env",
    "observation_size",
]
