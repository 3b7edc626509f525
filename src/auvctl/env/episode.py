"""One episode of a policy in a gymnasium environment: the loop every per-episode user
shares (the comparison harness, ``auvctl ship``'s re-evaluation, the C-APF-TD3 trainer's
periodic evaluation).  The PPO trainer plays its train-eval episodes in lockstep on the
batched core instead (``auvctl.hdao.trainer``), the same episodes and outcome codes.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from auvctl.env.config import EnvConfig
from auvctl.world.faults import ActuatorFaults
from auvctl.world.plant import PlantMismatch
from auvctl.world.sensing import CurrentKnowledge

#: ``act(observation, info) -> action``: a controller's decision function
Act = Callable[[np.ndarray, dict[str, Any]], Any]


#: what ``info`` holds for the metrics and the learners only, never for a controller: the
#: ground truth, and the reward terms and safe-RL cost (computed on the true obstacles)
HIDDEN = ("truth", "reward_terms", "cost")


def controller_view(info: dict[str, Any]) -> dict[str, Any]:
    """``info`` as a controller may see it: without the ground truth kept for metrics."""
    return {k: v for k, v in info.items() if k not in HIDDEN}


def controller_config(config: EnvConfig) -> EnvConfig:
    """The environment configuration a controller may see: its scenario without what says
    how the world deceives it (the actuator faults, the current estimate's errors, the
    plant's mismatch)."""
    sc = config.scenario.with_overrides(
        faults=ActuatorFaults(), current_knowledge=CurrentKnowledge(), mismatch=PlantMismatch()
    )
    return dataclasses.replace(config, scenario=sc)


@dataclass
class EpisodeEnd:
    """How an episode ended, with the per-step decision times (ns) and environment time."""

    outcome: str  # the environment's outcome, or "controller_error"
    reason: str  # the error message of a controller error, else ""
    steps: int
    ret: float  # summed reward
    info: dict[str, Any]  # the last info
    act_ns: list[int] = field(default_factory=list)
    env_ns: int = 0


def play_episode(
    env: gym.Env[Any, Any],
    act: Act,
    seed: int,
    on_reset: Callable[[dict[str, Any]], None] | None = None,
    on_step: Callable[[int, dict[str, Any]], None] | None = None,
    catch: bool = True,
) -> EpisodeEnd:
    """Reset ``env`` with ``seed`` and step it with ``act`` until the episode ends.

    ``act`` sees :func:`controller_view` of the info (no ground truth); ``on_reset`` and
    ``on_step`` get the whole info (for the metrics: pass a controller the view).  With
    ``catch``, an exception from ``act`` or a ``ValueError`` from the environment (a NaN
    or malformed action) ends the episode as ``controller_error``: a controller never
    takes the caller down.
    """
    obs, info = env.reset(seed=seed)
    if on_reset is not None:
        on_reset(info)
    end = EpisodeEnd("running", "", 0, 0.0, info)
    while True:
        t0 = time.perf_counter_ns()
        try:
            action = act(obs, controller_view(info))
        except Exception as exc:
            if not catch:
                raise
            end.outcome, end.reason = "controller_error", f"{type(exc).__name__}: {exc}"[:300]
            break
        t1 = time.perf_counter_ns()
        end.act_ns.append(t1 - t0)
        try:
            obs, r, term, trunc, info = env.step(action)
        except ValueError as exc:
            if not catch:
                raise
            end.outcome, end.reason = "controller_error", str(exc)[:300]
            break
        end.env_ns += time.perf_counter_ns() - t1
        end.ret += float(r)
        end.steps += 1
        end.info = info
        if on_step is not None:
            on_step(end.steps, info)
        if term or trunc:
            end.outcome = info["outcome"]
            break
    return end
