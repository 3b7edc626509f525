"""Controllers that run trained policies with numpy (no torch at decision time)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from auvctl.control.base import Controller
from auvctl.hdao.config import TrainConfig
from auvctl.training.checkpoint import CheckpointError, load_checkpoint
from auvctl.training.inference import NumpyMLP, ObservationNormaliser


class PolicyController(Controller):
    """The deterministic (mean) action of a trained flat policy, from a safe checkpoint."""

    name: ClassVar[str] = "policy"
    needs_weights: ClassVar[bool] = True

    def __init__(self, weights: str | Path) -> None:
        tensors, side = load_checkpoint(weights)
        meta = side["meta"]
        self.config = TrainConfig.from_dict(meta["config"])
        self.env_overrides = dict(self.config.env)  # the observation it was trained on
        body = NumpyMLP.from_state_dict(tensors, "actor.body.")
        # body layers, ReLU, then the mean head: one MLP, one call per decision
        self.net = NumpyMLP(
            [*body.weights, tensors["actor.mean.weight"]],
            [*body.biases, tensors["actor.mean.bias"]],
        )
        self.norm = ObservationNormaliser(tensors["rms.mean"], tensors["rms.var"])
        if self.net.in_features != int(meta["obs_dim"]):
            raise CheckpointError(
                f"{weights}: network input {self.net.in_features} does not "
                f"match the observation size {meta['obs_dim']}"
            )

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        a = self.net(self.norm(obs)).astype(np.float64)
        np.maximum(a, -1.0, out=a)
        np.minimum(a, 1.0, out=a)
        return a
