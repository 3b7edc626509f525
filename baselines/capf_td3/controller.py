"""The ``capf-td3`` controller: C-APF guidance, the trained TD3 actor (numpy), autopilots."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from auvctl.baselines.capf_td3.config import TD3Config
from auvctl.baselines.capf_td3.wrapper import CAPFTD3Env, CorrectionLayer
from auvctl.control.base import Controller
from auvctl.training.checkpoint import CheckpointError
from auvctl.training.inference import NumpyMLP
from auvctl.training.validate import (
    as_list,
    check_count,
    check_mlp,
    open_policy,
    policy_env,
    policy_identity,
    policy_observation_size,
)
from auvctl.world.scenarios import get_scenario


class CAPFTD3Controller(Controller):
    """Every ``decision_steps`` steps: the C-APF command and the actor's correction of it
    (deterministic, no exploration noise); every step: the autopilots track the result."""

    name: ClassVar[str] = "capf-td3"
    needs_weights: ClassVar[bool] = True

    def __init__(self, weights: str | Path) -> None:
        tensors, side, meta, self.config, where = open_policy(weights, TD3Config)
        self.env_overrides = policy_env(self.config.env, where)  # never the world
        self.weights_sha256 = policy_identity(side)  # tensors + sidecar: in compare's hashes
        hidden = as_list(self.config.hidden, "meta.config.hidden", where)
        n_in = policy_observation_size(self.env_overrides, where)
        if int(meta["obs_dim"]) != n_in + CAPFTD3Env.N_EXTRA:
            raise CheckpointError(
                f"{where}: meta.obs_dim is {meta['obs_dim']} (expected "
                f"{n_in + CAPFTD3Env.N_EXTRA}, the augmented observation)"
            )
        keys = [f"actor.mu.{2 * k}" for k in range(len(hidden) + 1)]
        check_mlp(tensors, keys, (int(meta["obs_dim"]), *hidden, 3), where)
        check_count(self.config.wrapper.decision_steps, "wrapper.decision_steps", where, 1, 100)
        self.actor = NumpyMLP.from_state_dict(tensors, "actor.mu.", output="tanh")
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
