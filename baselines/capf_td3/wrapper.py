"""The environment TD3 sees in C-APF-TD3: corrections to the C-APF commands.

Action (Box[-1, 1]^3): heading offset (x ``psi_offset``), flight-path offset
(x ``gamma_offset``) and speed change (x ``speed_range``) added to the C-APF command; the
LQR autopilots turn the result into thrust, rudder and stern plane.  Observation: the
environment's, plus the C-APF command relative to the AUV (sin and cos of the heading
error, the flight-path command).  Reward: the environment's (goal, progress, risk,
heading, terminal) minus ``lambda_path`` times the size of the correction, which keeps the
policy near the C-APF path unless deviating pays.  Every choice is ours (docs/capf_td3.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from auvctl.baselines.capf_td3.guidance import CAPFConfig, CAPFGuidance
from auvctl.control.autopilot import Autopilot
from auvctl.control.base import input_to_action
from auvctl.env.gym_env import AUVAvoidEnv


@dataclass(frozen=True)
class WrapperConfig:
    psi_offset: float = math.radians(45.0)
    gamma_offset: float = math.radians(15.0)
    cruise_speed: float = 1.5
    speed_range: float = 0.5
    lambda_path: float = 0.05
    capf: CAPFConfig = field(default_factory=CAPFConfig)


class CAPFTD3Env(gym.Wrapper):
    """Wraps :class:`~auvctl.env.gym_env.AUVAvoidEnv` for the TD3 layer of C-APF-TD3."""

    N_EXTRA = 3

    def __init__(self, env: AUVAvoidEnv, config: WrapperConfig | None = None) -> None:
        super().__init__(env)
        self.cfg = config or WrapperConfig()
        self.guidance = CAPFGuidance(self.cfg.capf)
        self.autopilot = Autopilot()
        sc = env.config.scenario
        self.dt, self.sense, self.auv_r, self.z_bounds = (
            sc.dt,
            sc.sensing_range,
            sc.auv_radius,
            sc.box.z,
        )
        base = env.observation_space
        lo = np.r_[base.low, -np.ones(self.N_EXTRA, np.float32)].astype(np.float32)
        hi = np.r_[base.high, np.ones(self.N_EXTRA, np.float32)].astype(np.float32)
        self.observation_space = gym.spaces.Box(lo, hi, dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), dtype=np.float32)
        self._info: dict[str, Any] = {}
        self._cmd = (0.0, 0.0)

    def _augment(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        self._cmd = self.guidance.command(info, self.dt, self.sense, self.auv_r, self.z_bounds)
        e = self._cmd[0] - float(info["auv_state"][5])
        extra = np.array([math.sin(e), math.cos(e), self._cmd[1] / self.cfg.capf.gamma_max])
        return np.r_[obs, extra].astype(np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self.guidance.reset()
        self.autopilot.reset()
        self._info = info
        return self._augment(obs, info), info

    def env_action(self, action: np.ndarray) -> np.ndarray:
        """The environment's normalised action for a TD3 correction ``action``."""
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        psi = self._cmd[0] + a[0] * self.cfg.psi_offset
        gamma = self._cmd[1] + a[1] * self.cfg.gamma_offset
        speed = self.cfg.cruise_speed + a[2] * self.cfg.speed_range
        info = self._info
        u = self.autopilot.command(
            info["auv_state"], psi, gamma, speed, self.dt, info.get("current")
        )
        return input_to_action(u, self.autopilot.u_min, self.autopilot.u_max)

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        obs, r, term, trunc, info = self.env.step(self.env_action(a))
        self._info = info
        r_path = -self.cfg.lambda_path * float(np.abs(a[:2]).sum())
        info = dict(info)
        info["reward_terms"] = {**info["reward_terms"], "path": r_path}
        return self._augment(obs, info), float(r + r_path), term, trunc, info
