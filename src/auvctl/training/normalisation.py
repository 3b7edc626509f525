"""Streaming observation statistics (what a policy normalises its observation with)."""

from __future__ import annotations

import numpy as np


class RunningMeanStd:
    """Streaming mean and variance of observations (Chan et al. parallel update).

    Saved state: ``mean``, ``var`` (tensors) and ``count`` (a float); nothing else.
    """

    def __init__(self, dim: int) -> None:
        self.mean = np.zeros(dim)
        self.var = np.ones(dim)
        self.count = 1e-4

    def update(self, x: np.ndarray) -> None:
        """Fold a batch ``x`` (N, dim) into the statistics."""
        bm, bv, bc = x.mean(axis=0), x.var(axis=0), x.shape[0]
        delta = bm - self.mean
        tot = self.count + bc
        self.mean = self.mean + delta * bc / tot
        m2 = self.var * self.count + bv * bc + delta**2 * self.count * bc / tot
        self.var = m2 / tot
        self.count = tot

    def normalise(self, x: np.ndarray) -> np.ndarray:
        """``(x - mean) / std`` clipped to [-10, 10]."""
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -10.0, 10.0)
