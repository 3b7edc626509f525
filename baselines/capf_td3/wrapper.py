"""The environment TD3 sees in C-APF-TD3: corrections to the C-APF commands.

Action (Box[-1, 1]^3): heading offset (x ``psi_offset``), flight-path offset
(x ``gamma_offset``) and speed change (x ``speed_range``) added to the C-APF command; the
LQR autopilots turn the result into thrust, rudder and stern plane at every 0.1 s step;
the C-APF command and TD3's correction are renewed every ``decision_steps`` steps.
Observation: the environment's, plus the C-APF command relative to the AUV (sin and cos
of the heading error, the flight-path
command).  Reward: the environment's (goal, progress, risk, heading, terminal) summed over
the decision, minus ``lambda_path`` times the size of the correction, which keeps the
policy near the C-APF path unless deviating pays.  Every choice is ours (docs/capf_td3.md).

:class:`CorrectionLayer` is that mapping alone; the training wrapper
(:class:`CAPFTD3Env`) and the ``capf-td3`` controller both use it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from auvctl.baselines.capf_td3.guidance import CAPFConfig, CAPFGuidance
from auvctl.control.autopilot import Autopilot
from auvctl.env.episode import controller_view
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.world.scenarios import Scenario


@dataclass(frozen=True)
class WrapperConfig:
    """Correction bounds (rad, m/s), path penalty (per rad of correction) and decision
    period (0.1 s environment steps)."""

    psi_offset: float = math.radians(45.0)
    gamma_offset: float = math.radians(15.0)
    cruise_speed: float = 1.5
    speed_range: float = 0.5
    lambda_path: float = 0.05
    decision_steps: int = 5
    capf: CAPFConfig = field(default_factory=CAPFConfig)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WrapperConfig:
        d = dict(d)
        if isinstance(d.get("capf"), dict):
            capf = dict(d["capf"])
            if isinstance(capf.get("apf"), dict):
                from auvctl.baselines.apf.controller import APFConfig

                apf = {k: tuple(v) if isinstance(v, list) else v for k, v in capf["apf"].items()}
                capf["apf"] = APFConfig(**apf)
            d["capf"] = CAPFConfig(**capf)
        return cls(**d)


class CorrectionLayer:
    """C-APF guidance + autopilots: TD3's correction -> the environment's action."""

    N_EXTRA = 3

    def __init__(self, config: WrapperConfig, scenario: Scenario) -> None:
        self.cfg = config
        self.guidance = CAPFGuidance(config.capf)
        self.autopilot = Autopilot()
        self.dt, self.sense, self.auv_r, self.z_bounds = (
            scenario.dt,
            scenario.sensing_range,
            scenario.auv_radius,
            scenario.box.z,
        )
        self.cmd = (0.0, 0.0)

    def reset(self) -> None:
        self.guidance.reset()
        self.autopilot.reset()

    def augment(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Advance the C-APF by one decision period and append its command to ``obs``
        (a new float32 array)."""
        period = self.dt * self.cfg.decision_steps
        self.cmd = self.guidance.command(info, period, self.sense, self.auv_r, self.z_bounds)
        e = self.cmd[0] - float(info["auv_state"][5])
        n = len(obs)
        out = np.empty(n + self.N_EXTRA, np.float32)
        out[:n] = obs
        out[n] = math.sin(e)
        out[n + 1] = math.cos(e)
        out[n + 2] = self.cmd[1] / self.cfg.capf.gamma_max
        return out

    def env_action(self, action: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The environment's normalised action for a TD3 correction ``action``."""
        a0 = min(max(float(action[0]), -1.0), 1.0)
        a1 = min(max(float(action[1]), -1.0), 1.0)
        a2 = min(max(float(action[2]), -1.0), 1.0)
        psi = self.cmd[0] + a0 * self.cfg.psi_offset
        gamma = self.cmd[1] + a1 * self.cfg.gamma_offset
        speed = self.cfg.cruise_speed + a2 * self.cfg.speed_range
        return self.autopilot.action(
            info["auv_state"], psi, gamma, speed, self.dt, info.get("current")
        )


class CAPFTD3Env(gym.Wrapper):
    """Wraps :class:`~auvctl.env.gym_env.AUVAvoidEnv` for the TD3 layer of C-APF-TD3.

    ``seeds``: optional callable giving the episode seed of each reset (training uses
    ``episode_seed("train", ...)``); otherwise the seed passed to ``reset`` is used.
    """

    N_EXTRA = CorrectionLayer.N_EXTRA

    def __init__(
        self,
        env: AUVAvoidEnv,
        config: WrapperConfig | None = None,
        seeds: Any = None,
    ) -> None:
        super().__init__(env)
        self.cfg = config or WrapperConfig()
        self.layer = CorrectionLayer(self.cfg, env.config.scenario)
        self.seeds = seeds
        base = env.observation_space
        lo = np.r_[base.low, -np.ones(self.N_EXTRA, np.float32)].astype(np.float32)
        hi = np.r_[base.high, np.ones(self.N_EXTRA, np.float32)].astype(np.float32)
        self.observation_space = gym.spaces.Box(lo, hi, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self._info: dict[str, Any] = {}

    @property
    def guidance(self) -> CAPFGuidance:
        return self.layer.guidance

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        if self.seeds is not None:
            kwargs["seed"] = int(self.seeds())
        obs, info = self.env.reset(**kwargs)
        self.layer.reset()
        self._info = controller_view(info)  # the C-APF layer never sees the truth
        return self.layer.augment(obs, self._info), info

    def env_action(self, action: np.ndarray) -> np.ndarray:
        """The environment's normalised action for a TD3 correction ``action``."""
        return self.layer.env_action(action, self._info)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        total = 0.0
        for _ in range(self.cfg.decision_steps):
            obs, r, term, trunc, info = self.env.step(self.layer.env_action(a, self._info))
            self._info = controller_view(info)
            total += float(r)
            if term or trunc:
                break
        r_path = -self.cfg.lambda_path * float(np.abs(a[:2]).sum())
        info = dict(info)
        info["reward_terms"] = {**info["reward_terms"], "path": r_path}
        return self.layer.augment(obs, self._info), total + r_path, term, trunc, info
