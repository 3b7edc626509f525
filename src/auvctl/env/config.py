"""Environment configuration: rewards, observation and risk (all weights in one place)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from auvctl.risk import RISK_TERMS, CTIParams, RiskConfig
from auvctl.world.currents import CurrentSpec
from auvctl.world.scenarios import Scenario, get_scenario


@dataclass(frozen=True)
class RewardConfig:
    """Weights of the low-level reward (paper Sec. 2.4.3; the paper leaves the values open).

    Per step: ``R = R_goal + R_progress + R_avoid + R_err`` plus a terminal term.

    * ``R_goal``: ``r_goal`` within ``d_g`` (then the episode ends), ``r_near`` within ``d_n``,
      else ``-lambda_1 |P - P_goal|``.
    * ``R_progress = progress * (d_{t-1} - d_t)``: potential-based shaping (Ng et al. 1999;
      leaves the optimal policy unchanged); our addition, set 0 to drop it.
    * ``R_avoid = -lambda_c max_k risk_k - lambda_v r_vel``, ``r_vel = k_v v_c / v_ref`` for the
      largest closing speed ``v_c > 0`` among obstacles within ``rho_th`` (clearance, m).
    * ``R_err = -lambda_2 |psi_LOS0 - psi|`` (wrapped to [0, pi]).
    """

    r_goal: float = 100.0
    r_near: float = 0.05
    lambda_1: float = 0.002  # 1/m per step
    progress: float = 1.0  # per m of distance gained
    lambda_c: float = 1.0
    lambda_v: float = 0.5
    k_v: float = 1.0
    v_ref: float = 2.0  # m/s
    rho_th: float = 10.0  # m
    lambda_2: float = 0.02  # 1/rad per step
    r_collision: float = -100.0
    r_left_workspace: float = -50.0
    r_numerical_failure: float = -100.0
    r_timeout: float = 0.0
    # safe-RL cost (Safety-Gymnasium's convention): info["cost"] is 1 in a step that ends
    # with the surface clearance to a real obstacle below this, else 0; not in the reward
    cost_margin: float = 1.0  # m

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _finite(getattr(self, f.name), f"reward.{f.name}")


def _finite(v: Any, name: str) -> None:
    """ValueError unless ``v`` is a finite real number (not a bool)."""
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
        raise ValueError(f"{name} is {v!r}; it must be a finite number")


MAX_K_NEAREST = 64  # obstacle slots an observation may have


@dataclass(frozen=True)
class ObservationConfig:
    """Observation layout knobs (the index-by-index layout is in docs/environment.md)."""

    k_nearest: int = 5  # obstacle slots in the observation
    risk_in_obs: bool = True  # False: the risk slot is zero (HDAO-CO)
    clip: float = 10.0

    def __post_init__(self) -> None:
        k = self.k_nearest
        if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= MAX_K_NEAREST:
            raise ValueError(f"observation.k_nearest is {k!r}; it must be 1..{MAX_K_NEAREST}")
        if not isinstance(self.risk_in_obs, bool):
            raise ValueError(f"observation.risk_in_obs is {self.risk_in_obs!r}, not true/false")
        _finite(self.clip, "observation.clip")
        if self.clip <= 0:
            raise ValueError(f"observation.clip is {self.clip!r}; it must be positive")


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an environment instance."""

    scenario: Scenario = field(default_factory=lambda: get_scenario("static"))
    risk: str = "cti"
    risk_config: RiskConfig = field(default_factory=RiskConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    observation: ObservationConfig = field(default_factory=ObservationConfig)

    def __post_init__(self) -> None:
        if self.risk not in RISK_TERMS:
            raise ValueError(
                f"unknown risk term {self.risk!r}; choose from {', '.join(RISK_TERMS)}"
            )
        if self.observation.k_nearest < 1:
            raise ValueError("observation.k_nearest must be >= 1")

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def make_config(
    scenario: str | Scenario = "static",
    risk: str = "cti",
    current: str | CurrentSpec | None = None,
    reward: RewardConfig | dict[str, Any] | None = None,
    observation: ObservationConfig | dict[str, Any] | None = None,
    risk_config: RiskConfig | dict[str, Any] | None = None,
    **scenario_overrides: Any,
) -> EnvConfig:
    """Build an :class:`EnvConfig` from the environment's keyword arguments."""
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if current is not None:
        sc = sc.with_overrides(
            current=CurrentSpec(current) if isinstance(current, str) else current
        )
    if scenario_overrides:
        sc = sc.with_overrides(**scenario_overrides)
    if isinstance(reward, dict):
        reward = RewardConfig(**reward)
    if isinstance(observation, dict):
        observation = ObservationConfig(**observation)
    if isinstance(risk_config, dict):  # e.g. from a policy's sidecar (JSON)
        rc = dict(risk_config)
        if isinstance(rc.get("cti"), dict):
            rc["cti"] = CTIParams(**rc["cti"])
        risk_config = RiskConfig(**rc)
    return EnvConfig(
        scenario=sc,
        risk=risk,
        risk_config=risk_config or RiskConfig(),
        reward=reward or RewardConfig(),
        observation=observation or ObservationConfig(),
    )


def wrap_angle(a: Any) -> Any:
    """Wrap angles (rad) to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
