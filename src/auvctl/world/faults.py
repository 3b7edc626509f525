"""Actuator faults: what happens between a controller's command and the plant's actuators.

Four faults, each off by default and each combinable with the others:

* **stuck fin**: at a random onset time one fin (rudder or stern plane, equally likely)
  freezes at the angle it has then, for the rest of the episode;
* **slow fins**: the fin slew rate falls to a fraction of the nominal 30 deg/s;
* **thrust loss**: the propeller delivers only a fraction of the commanded thrust
  (drawn per episode);
* **delay**: every command reaches the actuators this many seconds late.

Controllers are not told (``info["applied_input"]`` still reports the fins' measured
angles, as a real vehicle's fin feedback would).  The draws come from the episode's own
seed (:attr:`auvctl.world.scenarios.Episode.fault_key`): identical for every method.
Distributions and reasons: docs/scenarios.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ActuatorFaults:
    """Which faults an episode has (SI units: s, fractions)."""

    stuck_fin: bool = False
    stuck_onset: tuple[float, float] = (5.0, 30.0)  # s, uniform
    fin_rate_scale: float = 1.0  # share of the nominal fin slew rate
    thrust_scale: tuple[float, float] = (1.0, 1.0)  # share of the commanded thrust, uniform
    delay: float = 0.0  # s

    def __post_init__(self) -> None:
        lo, hi = self.stuck_onset
        if not (0 <= lo <= hi and math.isfinite(hi)):
            raise ValueError("faults: stuck_onset must be 0 <= low <= high seconds")
        if not (0 < self.fin_rate_scale <= 1):
            raise ValueError("faults: fin_rate_scale must be in (0, 1]")
        a, b = self.thrust_scale
        if not (0 <= a <= b <= 1):
            raise ValueError("faults: thrust_scale must be 0 <= low <= high <= 1")
        if not (0 <= self.delay <= 10 and math.isfinite(self.delay)):
            raise ValueError("faults: delay must be between 0 and 10 seconds")

    @property
    def active(self) -> bool:
        return (
            self.stuck_fin
            or self.fin_rate_scale < 1
            or self.thrust_scale != (1.0, 1.0)
            or self.delay > 0
        )


class ActuatorChannel:
    """Applies an episode's faults to the commands of N vehicles (N, 3: N, rad, rad)."""

    #: arrays a snapshot restores (``AUVAvoidCore.snapshot``); none without faults
    STATE: tuple[str, ...] = ()
    CONSTANTS: tuple[str, ...] = ()

    def __init__(self, faults: ActuatorFaults, n: int, dt: float, fin_rate: float) -> None:
        self.faults, self.dt = faults, dt
        self.active = faults.active
        if not self.active:
            return
        lag = faults.delay / dt
        if abs(lag - round(lag)) > 1e-9:
            raise ValueError(
                f"faults: delay {faults.delay} s is not a whole number of {dt} s steps"
            )
        if faults.fin_rate_scale < 1 and not math.isfinite(fin_rate):
            raise ValueError("faults: fin_rate_scale needs a model with a fin rate limit")
        self.STATE = (
            "thrust",
            "stuck_axis",
            "stuck_step",
            "stuck_angle",
            "queue",
            "head",
            "before_loss",
        )
        self.CONSTANTS = ("_config",)
        self._config = np.array(
            [faults.stuck_fin, *faults.stuck_onset, faults.fin_rate_scale, *faults.thrust_scale,
             faults.delay, dt, fin_rate], dtype=float
        )  # fmt: skip
        self.thrust = np.ones(n)
        self.stuck_axis = np.zeros(n, dtype=np.int64)  # 1 rudder, 2 stern plane, 0 none
        self.stuck_step = np.zeros(n, dtype=np.int64)
        self.stuck_angle = np.zeros(n)
        self.lag = round(faults.delay / dt)
        self.queue = np.zeros((n, self.lag + 1, 3))
        self.head = np.zeros(n, dtype=np.int64)
        self._rate = faults.fin_rate_scale * fin_rate * dt  # rad per step
        self._out = np.zeros((n, 3))
        self.before_loss = np.zeros(n)  # the thrust the controller's command asks for (N)

    def reset(self, i: int, key: int, u0: np.ndarray) -> None:
        """Draw environment i's faults for a new episode; ``u0`` the initial input."""
        if not self.active:
            return
        f = self.faults
        g = np.random.default_rng(key)
        self.thrust[i] = g.uniform(*f.thrust_scale)
        axis = 1 + int(g.integers(0, 2))
        onset = g.uniform(*f.stuck_onset)
        self.stuck_axis[i] = axis if f.stuck_fin else 0
        self.stuck_step[i] = round(onset / self.dt)
        self.stuck_angle[i] = math.nan  # taken at the onset
        self.queue[i] = u0
        self.head[i] = 0
        self.before_loss[i] = u0[0]

    def apply(self, u_cmd: np.ndarray, u_applied: np.ndarray, steps: np.ndarray) -> np.ndarray:
        """The commands the actuators receive at step ``steps`` (N,), given the controllers'
        ``u_cmd`` and the inputs applied at the last step."""
        if not self.active:
            return u_cmd
        out = self._out
        if self.lag:  # a ring buffer of lag + 1 commands per vehicle
            idx = np.arange(len(self.head))
            self.queue[idx, self.head] = u_cmd
            self.head = (self.head + 1) % (self.lag + 1)
            np.copyto(out, self.queue[idx, self.head])
        else:
            np.copyto(out, u_cmd)
        np.copyto(self.before_loss, out[:, 0])
        out[:, 0] *= self.thrust
        if self._rate < math.inf and self.faults.fin_rate_scale < 1:
            lo, hi = u_applied[:, 1:] - self._rate, u_applied[:, 1:] + self._rate
            np.clip(out[:, 1:], lo, hi, out=out[:, 1:])
        for i in np.flatnonzero(self.stuck_axis):
            if steps[i] >= self.stuck_step[i]:
                a = self.stuck_axis[i]
                if math.isnan(self.stuck_angle[i]):
                    self.stuck_angle[i] = u_applied[i, a]
                out[i, a] = self.stuck_angle[i]
        return out

    def reported(self, u_applied: np.ndarray) -> np.ndarray:
        """The inputs (N, 3) a controller is told were applied: the fins' measured angles,
        and the thrust its own command asked for (a vehicle cannot measure thrust loss)."""
        if not self.active:
            return u_applied
        rep = u_applied.copy()
        rep[:, 0] = self.before_loss
        return rep
