"""Per-episode metrics from a recorded trajectory (the paper's Avoid, Time, MinDis, Rud and more).

* ``time_s``: episode duration (s); the tables average it over successful episodes.
* ``min_dis_m``: minimum surface clearance to any obstacle (m; negative = penetration).
* ``rud_tv_deg``: total rudder variation, sum of |delta_r(k+1) - delta_r(k)| of the applied
  rudder angle (deg): the paper's "Rud" (its values only make sense as a total, see the
  reading guide); ``stern_tv_deg`` the same for the stern plane; ``rud_max_step_deg`` the
  largest single-step rudder change.
* ``path_m``: length of the path over ground (m).
* ``energy_j``: propulsive work, sum of thrust x max(surge through the water, 0) x dt (J).
* ``peak_cti``: the largest continuous CTI met during the episode (same scale for every
  method, whatever risk term its observation uses).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

METRIC_COLUMNS = (
    "time_s",
    "min_dis_m",
    "rud_tv_deg",
    "stern_tv_deg",
    "rud_max_step_deg",
    "path_m",
    "energy_j",
    "peak_cti",
    "steps",
)


@dataclass
class Recorder:
    """Preallocated per-step buffers for one episode (no allocation while stepping)."""

    max_steps: int

    def __post_init__(self) -> None:
        n = self.max_steps + 1
        self.x = np.zeros((n, 12))
        self.u = np.zeros((n, 3))
        self.vc = np.zeros((n, 3))
        self.min_clear = np.full(n, np.inf)
        self.cti = np.zeros(n)
        self.t = np.zeros(n)
        self.k = 0

    def start(self, info: dict) -> None:
        self.k = 0
        self.record(info)

    def record(self, info: dict) -> None:
        k = self.k
        if k >= self.x.shape[0]:
            return
        self.x[k] = info["auv_state"]
        self.u[k] = info["truth"]["applied_input"]  # what the actuators really did
        self.vc[k] = info["truth"]["current"]  # the water the vehicle really moves in
        self.min_clear[k] = info["truth"]["min_clearance"]  # the real obstacles
        self.cti[k] = info["truth"]["cti_max"]
        self.t[k] = info["t"]
        self.k = k + 1


def _surge_through_water(x: np.ndarray, vc: np.ndarray) -> np.ndarray:
    th, psi = x[:, 4], x[:, 5]
    cth, sth = np.cos(th), np.sin(th)
    cps, sps = np.cos(psi), np.sin(psi)
    # first row of R^T: body x axis in NED
    bx = np.stack([cps * cth, sps * cth, -sth], axis=1)
    return x[:, 6] - np.sum(bx * vc, axis=1)


def episode_metrics(rec: Recorder, dt: float) -> dict[str, float]:
    """Metrics of the recorded episode (see the module docstring)."""
    k = rec.k
    x, u = rec.x[:k], rec.u[:k]
    if k < 2:
        return {c: math.nan for c in METRIC_COLUMNS} | {"steps": 0.0}
    drud = np.abs(np.diff(u[:, 1]))
    dst = np.abs(np.diff(u[:, 2]))
    ur = _surge_through_water(x, rec.vc[:k])
    return {
        "time_s": float(rec.t[k - 1]),
        "min_dis_m": float(np.min(rec.min_clear[:k])),
        "rud_tv_deg": float(np.degrees(drud.sum())),
        "stern_tv_deg": float(np.degrees(dst.sum())),
        "rud_max_step_deg": float(np.degrees(drud.max())),
        "path_m": float(np.linalg.norm(np.diff(x[:, 0:3], axis=0), axis=1).sum()),
        "energy_j": float(np.sum(u[1:, 0] * np.maximum(ur[1:], 0.0)) * dt),
        "peak_cti": float(np.max(rec.cti[:k])),
        "steps": float(k - 1),
    }
