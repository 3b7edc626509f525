"""What the vehicle knows of the current, as opposed to the current itself.

A real AUV does not know the water's velocity: it estimates it, typically as the
difference between its DVL's bottom-track (over ground) and water-track (through water)
velocities, or from its navigation filter.  Such an estimate is biased (DVL scale and
alignment errors, compass error) and noisy.  :class:`CurrentKnowledge` says what every
controller is given, in the observation and in ``info["current"]``; the plant always
moves in the true current, which stays in ``info["truth"]`` for the metrics only.

Modes: ``truth`` (the paper's setting: the true current at the vehicle), ``none`` (no
current information: zeros), ``estimate`` (truth + a per-episode constant bias + a
first-order Gauss-Markov error).  The draws come from the episode's own seed
(:attr:`auvctl.world.scenarios.Episode.sensing_key`): identical for every method.
Distributions and their reasons: docs/scenarios.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvctl import kernels

KNOWLEDGE_MODES = ("truth", "none", "estimate")


@dataclass(frozen=True)
class CurrentKnowledge:
    """What controllers are told of the current (NED, m/s; times s)."""

    mode: str = "truth"
    bias_sigma: tuple[float, float, float] = (0.05, 0.05, 0.01)  # per-episode constant
    noise_sigma: tuple[float, float, float] = (0.03, 0.03, 0.005)  # stationary std
    noise_tau: float = 20.0  # correlation time of the Gauss-Markov error

    def __post_init__(self) -> None:
        if self.mode not in KNOWLEDGE_MODES:
            raise ValueError(
                f"current knowledge {self.mode!r}: choose from {', '.join(KNOWLEDGE_MODES)}"
            )
        for name in ("bias_sigma", "noise_sigma"):
            sig = getattr(self, name)
            if len(sig) != 3 or not all(math.isfinite(s) and s >= 0 for s in sig):
                raise ValueError(f"current knowledge: {name} needs 3 values >= 0 (m/s)")
        if not (math.isfinite(self.noise_tau) and self.noise_tau > 0):
            raise ValueError("current knowledge: noise_tau must be a positive number of seconds")


class CurrentEstimator:
    """The current every controller of N environments is told (NED m/s, (N, 3))."""

    #: arrays a snapshot restores (``AUVAvoidCore.snapshot``); none when told the truth
    STATE: tuple[str, ...] = ()
    CONSTANTS: tuple[str, ...] = ()

    def __init__(self, knowledge: CurrentKnowledge, n: int, dt: float) -> None:
        self.knowledge = knowledge
        self.known = np.zeros((n, 3))
        if knowledge.mode == "estimate":
            self.STATE = ("known", "bias", "error", "key", "step_count")
            self.CONSTANTS = ("_config",)
            self._config = np.array(
                [*knowledge.bias_sigma, *knowledge.noise_sigma, knowledge.noise_tau, dt]
            )
            self.bias = np.zeros((n, 3))
            self.error = np.zeros((n, 3))
            self.key = np.zeros(n, dtype=np.uint64)
            self.step_count = np.zeros(n, dtype=np.int64)
            self._sigma = np.asarray(knowledge.noise_sigma, dtype=float)
            self._a = math.exp(-dt / knowledge.noise_tau)
        elif knowledge.mode == "none":
            self.STATE = ("known",)

    def reset(self, i: int, key: int) -> None:
        """Start environment i's estimate error for a new episode (seeded by ``key``)."""
        if self.knowledge.mode != "estimate":
            return
        g = np.random.default_rng(key)
        self.bias[i] = g.normal(0.0, 1.0, 3) * np.asarray(self.knowledge.bias_sigma)
        self.error[i] = g.normal(0.0, 1.0, 3) * self._sigma  # stationary start
        self.key[i] = np.uint64(g.integers(0, 2**63))
        self.step_count[i] = 0

    def advance(self) -> None:
        """One environment step of the error process (exact Gauss-Markov update)."""
        if self.knowledge.mode == "estimate":
            kernels.gauss_markov_advance(
                self.error, self._sigma, self._a, self.key, self.step_count
            )

    def tell(self, true_current: np.ndarray) -> np.ndarray:
        """The current controllers are told, given the true one (N, 3)."""
        mode = self.knowledge.mode
        if mode == "truth":
            return true_current
        if mode == "estimate":
            np.add(true_current, self.bias, out=self.known)
            self.known += self.error
        return self.known
