"""The controller API every method implements (RMPC, C-APF-TD3, PPO, HDAO, APF, yours).

A controller is reset at the start of each episode with the episode seed and the world
(the environment's structured state at t = 0 plus its configuration), then asked for one
action per step.  Actions are the environment's normalised commands in [-1, 1]^3
(thrust, rudder, stern plane).  Learned controllers read ``obs``; model-based ones read
``info`` (AUV state, goal, obstacles, current; see docs/environment.md).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np


class MethodUnavailable(RuntimeError):
    """A method cannot run here (not implemented yet, or its trained weights are missing)."""


class Controller(ABC):
    """Base class of all controllers.

    Class attributes: ``name`` (registry name), ``needs_weights`` (True for learned
    methods), ``env_overrides`` (environment keywords the method needs, e.g. its risk term
    ``{"risk": "dcpa"}``; the world is the same whatever they are).
    """

    name: ClassVar[str] = "controller"
    needs_weights: ClassVar[bool] = False
    env_overrides: ClassVar[dict[str, Any]] = {}

    def reset(self, seed: int, world: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Start an episode. ``world`` is the reset ``info`` plus ``world["config"]``."""

    @abstractmethod
    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The action (3,) in [-1, 1] for this step."""

    def episode_stats(self) -> dict[str, float]:
        """Per-episode figures the harness records (e.g. solver fallbacks); default none."""
        return {}

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources (solvers, sessions)."""


def input_to_action(u: np.ndarray, u_min: np.ndarray, u_max: np.ndarray) -> np.ndarray:
    """Actuator commands [thrust N, rudder rad, stern rad] -> normalised action in [-1, 1]."""
    out = np.empty(3)
    for i in range(3):  # scalars: numpy's per-call cost on 3-vectors exceeds the arithmetic
        a = 2.0 * (float(u[i]) - float(u_min[i])) / (float(u_max[i]) - float(u_min[i])) - 1.0
        out[i] = min(max(a, -1.0), 1.0)
    return out


def present(obstacles: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The obstacles that are there: ``info["obstacles"]`` (fixed-size arrays over the
    obstacle slots, so that vector environments can stack them) without its padding
    rows. Keys ``pos`` (M, 3) NED m, ``vel`` (M, 3) m/s, ``radius`` (M,) m."""
    keep = np.asarray(obstacles["active"], dtype=bool)
    return {k: np.asarray(obstacles[k])[keep] for k in ("pos", "vel", "radius")}
