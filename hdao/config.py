"""Training configurations: one trainer, methods differ by configuration only."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class TrainConfig:
    """PPO settings (paper Tables 1-2 where it gives them) and the environment variant.

    ``rollout`` is the paper's "training steps" 1024 read as the PPO rollout length (total
    over all environments); batch 64, gamma 0.99, ReLU networks, actor/critic learning rates
    1e-4 / 2.5e-4 and hidden sizes (256, 128, 128) of its low level.  Values the paper
    leaves open (GAE lambda, clip range, epochs, reward scale) are common PPO defaults.
    """

    method: str = "ppo"
    scenarios: tuple[str, ...] = ("static", "low-speed", "high-speed")
    envs_per_scenario: int = 3
    rollout: int = 1024
    batch_size: int = 64
    epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip: float = 0.2
    lr_actor: float = 1e-4
    lr_critic: float = 2.5e-4
    max_grad_norm: float = 0.5
    ent_coef: float = 0.0
    reward_scale: float = 0.1
    actor_hidden: tuple[int, ...] = (256, 128, 128)
    critic_hidden: tuple[int, ...] = (256, 128, 128)
    log_std_bounds: tuple[float, float] = (-5.0, 0.5)
    total_steps: int = 1_000_000
    eval_every: int = 10  # updates
    eval_episodes: int = 10  # per scenario, on "train-eval" seeds (never compare's)
    checkpoint_every: int = 10  # updates
    seed: int = 0
    torch_threads: int = 1
    env: dict[str, Any] = field(default_factory=dict)  # environment keywords (risk, ...)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = dict(d)
        for k in ("scenarios", "actor_hidden", "critic_hidden", "log_std_bounds"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)

    @property
    def n_envs(self) -> int:
        return self.envs_per_scenario * len(self.scenarios)

    @property
    def steps_per_env(self) -> int:
        return -(-self.rollout // self.n_envs)


#: the flat PPO baseline: the same observation and low-level reward as HDAO (CTI included)
METHOD_CONFIGS: dict[str, TrainConfig] = {
    "ppo": TrainConfig(method="ppo"),
}
