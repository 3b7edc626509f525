"""A safety layer: a primary controller flies until a collision (or an exit from the
workspace) is near, then a fallback controller takes over until the threat has passed.

The threat is read from what the vehicle can tell (``info``: the truth, or its sonar
tracks under the sonar condition), AUV and obstacles moving on at constant ground
velocity (NED) for ``look_ahead`` seconds:

* an obstacle: the surface clearance (m) at the closest point of approach within the
  look-ahead falls below ``clearance``;
* the workspace: where the vehicle will be after the look-ahead lies within
  ``boundary_margin`` (m) of a face of the mission box, or beyond it (the box is convex,
  so this covers the whole straight path; the box is the mission's, known);
* optionally the paper's Collision Threat Index of the most threatening obstacle
  (``info["cti_max"]``) reaches ``engage_cti``.

The fallback is reset when it takes over (its loops start from the vehicle's state, not
from a history it did not fly), keeps control at least ``hold`` seconds and hands back
once no threat is left.  The primary sees every step, so a learned primary keeps its
decision clock and subgoal.  The layer knows nothing of which controllers it composes:
the registry builds ``METHOD+shield`` from the method and the ``apf`` fallback
(docs/controllers.md, "The safety layer").
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from auvctl.control.base import Controller
from auvctl.kernels import njit


@dataclass(frozen=True)
class ShieldConfig:
    """When the fallback takes over (m, s; CTI in [0, 1]).  The defaults were chosen on
    development seeds (compare --seed 777 and 778), never on compare's seeds."""

    clearance: float = 2.5  # m: engage if the predicted CPA clearance falls below this
    look_ahead: float = 5.0  # s: closest approaches and boundaries within this time count
    boundary_margin: float | None = 1.0  # m from the box's faces at the look-ahead (None: off)
    engage_cti: float | None = None  # engage also at this CTI or more (None: off)
    hold: float = 2.0  # s: the fallback keeps control at least this long

    def __post_init__(self) -> None:
        for name in ("clearance", "look_ahead", "hold", "boundary_margin"):
            v = getattr(self, name)
            if v is None and name == "boundary_margin":
                continue
            if not (_number(v) and 0.0 <= v <= LIMIT):
                raise ValueError(
                    f"shield: {name} must be a number in [0, {LIMIT:g}], got {repr(v)[:40]}"
                )
        c = self.engage_cti
        if c is not None and not (_number(c) and 0.0 < c <= 1.0):
            raise ValueError(f"shield: engage_cti must be in (0, 1] or null, got {repr(c)[:40]}")


#: the largest setting accepted (m or s): larger ones mean nothing in a 120 m box
LIMIT = 1e4


def _number(v: Any) -> bool:
    """A finite int or float (not a bool, not an int too large for a float)."""
    if not isinstance(v, int | float) or isinstance(v, bool):
        return False
    try:
        return math.isfinite(float(v))
    except OverflowError:
        return False


@njit(cache=True)
def threat_ahead(  # type: ignore[no-untyped-def]
    x, ob_pos, ob_vel, ob_rad, ob_active, auv_r, look, clearance, box, margin
):
    """Whether, at constant ground velocities over ``look`` s, the vehicle of state ``x``
    (12,) comes within ``clearance`` (m, surfaces) of an active obstacle or within
    ``margin`` (m; negative: not checked) of a face of ``box`` (6,: x, y, z bounds, NED)."""
    cphi, sphi = math.cos(x[3]), math.sin(x[3])
    cth, sth = math.cos(x[4]), math.sin(x[4])
    cps, sps = math.cos(x[5]), math.sin(x[5])
    u, v, w = x[6], x[7], x[8]
    vx = cps * cth * u + (-sps * cphi + cps * sth * sphi) * v + (sps * sphi + cps * cphi * sth) * w
    vy = sps * cth * u + (cps * cphi + sphi * sth * sps) * v + (-cps * sphi + sth * sps * cphi) * w
    vz = -sth * u + cth * sphi * v + cth * cphi * w
    if margin >= 0.0:
        p = (x[0] + vx * look, x[1] + vy * look, x[2] + vz * look)
        for i in range(3):
            if p[i] < box[2 * i] + margin or p[i] > box[2 * i + 1] - margin:
                return True
    for k in range(ob_rad.shape[0]):
        if not ob_active[k]:
            continue
        rx, ry, rz = ob_pos[k, 0] - x[0], ob_pos[k, 1] - x[1], ob_pos[k, 2] - x[2]
        wx, wy, wz = ob_vel[k, 0] - vx, ob_vel[k, 1] - vy, ob_vel[k, 2] - vz
        w2 = wx * wx + wy * wy + wz * wz
        tau = 0.0
        if w2 > 1e-12:
            tau = min(max(-(rx * wx + ry * wy + rz * wz) / w2, 0.0), look)
        qx, qy, qz = rx + wx * tau, ry + wy * tau, rz + wz * tau
        if math.sqrt(qx * qx + qy * qy + qz * qz) - ob_rad[k] - auv_r < clearance:
            return True
    return False


class Shield(Controller):
    """``primary`` flies; ``fallback`` takes over while a collision or exit is near."""

    name: ClassVar[str] = "shield"

    def __init__(
        self, primary: Controller, fallback: Controller, config: ShieldConfig | None = None
    ) -> None:
        if fallback.env_overrides:
            raise ValueError("shield: the fallback must not need environment overrides")
        self.primary, self.fallback = primary, fallback
        self.cfg = config or ShieldConfig()
        self.needs_weights = primary.needs_weights  # type: ignore[misc]
        self.env_overrides = primary.env_overrides  # type: ignore[misc]
        self.dt, self.auv_radius = 0.1, 0.8
        self._hold_steps = math.ceil(self.cfg.hold / self.dt - 1e-9)
        self._box = np.full(6, np.nan)
        self._seed, self._world_config = 0, None
        self._margin = -1.0 if self.cfg.boundary_margin is None else self.cfg.boundary_margin
        self._reset_counts()

    def _reset_counts(self) -> None:
        self.engaged = False
        self._held = 0  # steps since the fallback took over
        self._steps = self._fallback_steps = self._engagements = 0

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        cfg = world.get("config")
        self._seed, self._world_config = seed, cfg
        self.dt, self.auv_radius, self._box = 0.1, 0.8, np.full(6, np.nan)  # no box: unchecked
        if cfg is not None:
            sc = cfg.scenario
            self.dt, self.auv_radius = sc.dt, sc.auv_radius
            self._box = np.array([*sc.box.x, *sc.box.y, *sc.box.z], dtype=np.float64)
        self._hold_steps = math.ceil(self.cfg.hold / self.dt - 1e-9)
        self.primary.reset(seed, world)
        self.fallback.reset(seed, world)
        self._reset_counts()

    def threatened(self, info: dict[str, Any]) -> bool:
        """Whether a collision or an exit from the workspace is near (module docstring)."""
        c = self.cfg
        if c.engage_cti is not None and float(info["cti_max"]) >= c.engage_cti:
            return True
        ob = info["obstacles"]
        margin = self._margin if np.isfinite(self._box).all() else -1.0
        return bool(threat_ahead(
            np.asarray(info["auv_state"], dtype=np.float64),
            np.asarray(ob["pos"], dtype=np.float64).reshape(-1, 3),
            np.asarray(ob["vel"], dtype=np.float64).reshape(-1, 3),
            np.asarray(ob["radius"], dtype=np.float64),
            np.asarray(ob["active"], dtype=np.bool_),
            float(self.auv_radius), float(c.look_ahead), float(c.clearance), self._box,
            float(margin),
        ))  # fmt: skip

    def act(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        a = self.primary.act(obs, info)
        threat = self.threatened(info)
        if not self.engaged and threat:
            self.engaged, self._held = True, 0
            self._engagements += 1
            self.fallback.reset(self._seed, {**info, "config": self._world_config})
        elif self.engaged and self._held >= self._hold_steps and not threat:
            self.engaged = False
        self._steps += 1
        if not self.engaged:
            return a
        self._held += 1
        self._fallback_steps += 1
        return self.fallback.act(obs, info)

    def episode_stats(self) -> dict[str, float]:
        stats = dict(self.primary.episode_stats())
        stats["shield_share"] = self._fallback_steps / max(self._steps, 1)
        stats["shield_engagements"] = float(self._engagements)
        return stats

    def describe(self) -> dict[str, Any]:
        """The layer's settings."""
        return asdict(self.cfg)

    def close(self) -> None:
        self.primary.close()
        self.fallback.close()
