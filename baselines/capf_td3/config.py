"""C-APF-TD3's training configuration (torch-free: the controller reads it from a policy's
sidecar without importing the trainer)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from auvctl.baselines.capf_td3.wrapper import WrapperConfig


@dataclass(frozen=True)
class TD3Config:
    """TD3 settings (Fujimoto et al. 2018 defaults where [24] gives none; docs/capf_td3.md).

    Steps count TD3 decisions (``wrapper.decision_steps`` environment steps each);
    ``total_steps`` and ``--steps`` count environment steps, like the PPO trainer.
    """

    method: str = "capf-td3"
    scenarios: tuple[str, ...] = ("static", "low-speed", "high-speed")
    envs_per_scenario: int = 1
    hidden: tuple[int, ...] = (256, 256)
    learning_rate: float = 1e-3
    buffer_size: int = 200_000
    batch_size: int = 256
    tau: float = 0.005
    gamma: float = 0.99
    gradient_steps: int = 1  # per vector-env step
    policy_delay: int = 2
    action_noise: float = 0.1
    target_policy_noise: float = 0.2
    target_noise_clip: float = 0.5
    reward_scale: float = 0.1
    prefill: int = 5_000  # decisions of C-APF roll-outs in the buffer before learning
    prefill_noise: float = 0.3
    total_steps: int = 500_000
    eval_every: int = 10_000  # decisions
    eval_episodes: int = 10
    checkpoint_every: int = 10_000  # decisions
    seed: int = 0
    torch_threads: int = 1
    env: dict[str, Any] = field(default_factory=dict)
    wrapper: WrapperConfig = field(default_factory=WrapperConfig)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TD3Config:
        d = dict(d)
        for k in ("scenarios", "hidden"):
            if k in d:
                d[k] = tuple(d[k])
        if isinstance(d.get("wrapper"), dict):
            d["wrapper"] = WrapperConfig.from_dict(d["wrapper"])
        return cls(**d)

    @property
    def n_envs(self) -> int:
        return self.envs_per_scenario * len(self.scenarios)
