"""The ``capf-td3`` controller: C-APF guidance, the trained TD3 actor (numpy), autopilots."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from auvctl.baselines.capf_td3.train import TD3Config
from auvctl.baselines.capf_td3.wrapper import CorrectionLayer
from auvctl.control.base import Controller
from auvctl.training.checkpoint import CheckpointError, load_checkpoint
from auvctl.training.inference import NumpyMLP
from auvctl.world.scenarios import get_scenario


class CAPFTD3Controller(Controller):
    """Every ``decision_steps`` steps: the C-APF command and the actor's correction of it
    (deterministic, no exploration noise); every step: the autopilots track the result."""

    name: ClassVar[str] = "capf-td3"
    needs_weights: ClassVar[bool] = True

    def __init__(self, weights: str | Path) -> None:
        tensors, side = load_checkpoint(weights)
        meta = side["meta"]
        self.weights_sha256 = str(side["tensors_sha256"])  # enters compare's episode hashes
        self.config = TD3Config.from_dict(meta["config"])
        self.env_overrides = dict(self.config.env)
        self.actor = NumpyMLP.from_state_dict(tensors, "actor.mu.", output="tanh")
        if self.actor.in_features != int(meta["obs_dim"]):
            raise CheckpointError(f"{weights}: actor input does not match the observation")
        self.layer: CorrectionLayer | None = None
        self._k = 0
        self._a = np.zeros(3)

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        cfg = world.get("config")
        sc = getattr(cfg, "scenario", None) or get_scenario("static")
        self.layer = CorrectionLayer(self.config.wrapper, sc)
        self.layer.reset()
        self._k = 0

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        if self.layer is None:
            raise RuntimeError("reset() the controller before act()")
        if self._k % self.config.wrapper.decision_steps == 0:
            self._a = self.actor(self.layer.augment(obs, info)).astype(np.float64)
        self._k += 1
        return self.layer.env_action(self._a, info)
