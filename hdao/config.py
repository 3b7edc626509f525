"""Training configurations: one trainer, methods differ by configuration only."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from auvctl.world.scenarios import Scenario, get_scenario


@dataclass(frozen=True)
class TrainConfig:
    """PPO settings (paper Tables 1-2 where it gives them) and the environment variant.

    ``hierarchical=False`` is the flat ``ppo`` baseline; ``True`` adds HDAO's high level
    (subgoal + mode every ``macro_steps`` steps, docs/hdao.md) and ``curiosity`` is the
    bonus weight lambda of R_aug = (1 - lambda) R + lambda R_bonus (0 disables it).

    ``rollout`` is the paper's "training steps" 1024 read as the PPO rollout length (total
    over all environments); batch 64, gamma 0.99, ReLU networks, actor/critic learning rates
    1e-4 / 2.5e-4 and hidden sizes (256, 128, 128) of its low level.  Values the paper
    leaves open (GAE lambda, clip range, epochs, reward scale) are common PPO defaults.
    """

    method: str = "ppo"
    scenarios: tuple[str, ...] = ("static", "low-speed", "high-speed")
    envs_per_scenario: int = 3
    rollout: int = 1024
    action_repeat: int = 1  # decisions hold for this many 0.1 s environment steps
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
    log_std_init: float = -0.5
    total_steps: int = 1_000_000
    eval_every: int = 10  # updates
    eval_episodes: int = 10  # per scenario, on "train-eval" seeds (never compare's)
    checkpoint_every: int = 10  # updates
    seed: int = 0
    torch_threads: int = 1
    env: dict[str, Any] = field(default_factory=dict)  # environment keywords (risk, ...)
    lambda_fin_rate: float = 0.0  # per rad of fin movement, low level / flat (docs/training.md)
    # CAPS (Mysore et al., ICRA 2021) on the low level's mean action, added to the policy
    # loss: caps_temporal * |mu(s_t) - mu(s_t+1)| + caps_spatial * |mu(s) - mu(s + N(0, sigma))|
    caps_temporal: float = 0.0
    caps_spatial: float = 0.0
    caps_sigma: float = 0.05  # in normalised-observation units
    # domain randomisation: scenario overrides of the training episodes only (never of the
    # train-eval or compare episodes), e.g. {"mismatch": {"level": 0.2}} (docs/training.md)
    randomise: dict[str, Any] = field(default_factory=dict)
    # --- HDAO (unused when hierarchical is False)
    hierarchical: bool = False
    macro_steps: int = 10  # T: high-level period in low-level steps
    subgoal_scale: tuple[float, float, float] = (4.0, 4.0, 2.0)  # m, |g| bound (N, E, D)
    subgoal_lead: float = 0.0  # m: default subgoal this far along the line of sight
    subgoal_reached: float = 0.5  # m: the macro step ends early within this of the target
    lambda_subgoal: float = 0.02  # 1/m per step: the low level's -|s + g - s'| term
    lambda_subgoal_heading: float = 0.02  # 1/rad per step: heading error to the subgoal
    r_root: float = 0.2  # +r_root for the right mode, -r_root otherwise (per macro step)
    mode_risk: tuple[float, float] = (0.05, 0.3)  # right mode: navigate <= lo < both < hi <= avoid
    curiosity: float = 0.0  # lambda of the entropy bonus
    high_actor_hidden: tuple[int, ...] = (256, 256, 128)
    high_critic_hidden: tuple[int, ...] = (256, 256, 128)
    lr_high_actor: float = 1e-4
    lr_high_critic: float = 2.5e-4

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # a setting out of range fails here, in one line
            v = getattr(self, f.name)
            if f.type in ("int", "float") and (
                isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v)
            ):
                raise ValueError(f"{f.name} is {v!r}; it must be a finite number")
        for name in _AT_LEAST_ONE:
            if getattr(self, name) < 1:
                raise ValueError(f"{name} is {getattr(self, name)!r}; it must be at least 1")
        for name in ("gamma", "gae_lambda"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} is {getattr(self, name)!r}; it must be in (0, 1]")
        for name in self.scenarios:  # a bad randomisation fails here, in one line
            training_scenario(self, name)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> TrainConfig:
        d = dict(d)
        for k in (
            "scenarios",
            "actor_hidden",
            "critic_hidden",
            "log_std_bounds",
            "subgoal_scale",
            "mode_risk",
            "high_actor_hidden",
            "high_critic_hidden",
        ):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)

    @property
    def n_envs(self) -> int:
        return self.envs_per_scenario * len(self.scenarios)

    @property
    def steps_per_env(self) -> int:
        return -(-self.rollout // self.n_envs)


#: counts that must be at least 1 (a rollout of -5 steps has no meaning)
_AT_LEAST_ONE = ("envs_per_scenario", "rollout", "action_repeat", "batch_size", "epochs",
                 "total_steps", "torch_threads", "macro_steps")  # fmt: skip


def training_scenario(cfg: TrainConfig, name: str) -> Scenario:
    """Scenario ``name`` as the training episodes see it: with ``cfg.randomise``."""
    return get_scenario(name).with_overrides(**_tuples(cfg.randomise))


def _tuples(obj: Any) -> Any:
    """JSON's lists as the tuples the scenario settings are."""
    if isinstance(obj, dict):
        return {k: _tuples(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return tuple(_tuples(v) for v in obj)
    return obj


#: settings every method shares; where they depart from the paper's Tables 1-2 (learning
#: rates 1e-4 / 2.5e-4, batch 64, rollout 1024, a decision every 0.1 s) the reason and
#: the evidence are in docs/training.md: at the paper's settings no run here learned the
#: task within a session's budget.  Massively parallel PPO (384 environments, 32
#: decisions each per update, minibatch 1,024, 5 epochs): docs/training.md.
BASE = TrainConfig(
    envs_per_scenario=128,
    rollout=12288,
    batch_size=1024,
    epochs=5,
    lr_actor=3e-4,
    lr_critic=3e-4,
    lr_high_actor=3e-4,
    lr_high_critic=3e-4,
    log_std_bounds=(-5.0, 0.0),
    log_std_init=-0.5,
    action_repeat=5,
    total_steps=10_000_000,
    eval_every=10,
    checkpoint_every=10,
)

#: HDAO's own settings: the hierarchy (a macro step is 10 decisions = 5 s) and curiosity.
#: The subgoal is a bounded offset from a point up to ``subgoal_lead`` m along the line of
#: sight to the goal; 64 m (was 8 m until issue #16) calms the rudder and raises success
#: (docs/training.md, "The subgoal's lead")
_HDAO = dataclasses.replace(
    BASE,
    hierarchical=True,
    subgoal_scale=(8.0, 8.0, 3.0),
    subgoal_lead=64.0,
    subgoal_reached=1.0,
    curiosity=0.01,
)

#: CAPS smoothness regularisation of the low level's policy (Mysore et al., ICRA 2021),
#: given to every method of the family alike; a departure from the paper (docs/hdao.md),
#: chosen on the development seeds (docs/training.md, "Levers for issue #16")
SMOOTH: dict[str, float] = {"caps_temporal": 0.1, "caps_spatial": 0.05}

#: domain randomisation of ``hdao-dr``'s training episodes (issue #17; docs/training.md):
#: each episode draws a plant off by up to 20 % per parameter, 60-100 % of the commanded
#: thrust, a biased and noisy current estimate, and sees the obstacles through the sonar
#: and its tracker. Train-eval and compare episodes stay as their scenarios define them.
DOMAIN_RANDOMISATION: dict[str, Any] = {
    "mismatch": {"level": 0.2},
    "faults": {"thrust_scale": [0.6, 1.0]},
    "current_knowledge": {"mode": "estimate"},
    "sonar": {"mode": "sonar"},
}

#: one trainer; the methods differ by configuration only.  ``ppo`` is flat, with the same
#: observation and low-level reward as HDAO (CTI included) so the ablation is fair.
#: ``hdao-paper`` is HDAO as the paper describes it: no smoothness regularisation;
#: ``hdao-dr`` is HDAO trained with domain randomisation.
METHOD_CONFIGS: dict[str, TrainConfig] = {
    "ppo": dataclasses.replace(BASE, method="ppo", **SMOOTH),
    "hdao": dataclasses.replace(_HDAO, method="hdao", **SMOOTH),
    # CTI out of the observation; the avoidance reward is a plain distance penalty
    "hdao-co": dataclasses.replace(
        _HDAO,
        method="hdao-co",
        env={"risk": "distance", "observation": {"risk_in_obs": False}},
        **SMOOTH,
    ),
    "hdao-dcpa": dataclasses.replace(_HDAO, method="hdao-dcpa", env={"risk": "dcpa"}, **SMOOTH),
    "hdao-tcpa": dataclasses.replace(_HDAO, method="hdao-tcpa", env={"risk": "tcpa"}, **SMOOTH),
    "hdao-paper": dataclasses.replace(_HDAO, method="hdao-paper"),
    "hdao-dr": dataclasses.replace(
        _HDAO, method="hdao-dr", randomise=DOMAIN_RANDOMISATION, **SMOOTH
    ),
}
