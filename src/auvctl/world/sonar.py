"""A forward-looking sonar and a contact tracker: what the vehicle perceives of the obstacles.

With ``SonarConfig(mode="sonar")`` every controller, model-based or learned, is given
tracked contacts instead of the true obstacles (in the observation and in
``info["obstacles"]``); the truth stays in ``info["truth"]`` for the metrics.

* **Sonar** (every ``period`` s): an obstacle is detected with probability ``p_detect``
  when its surface is within ``range_max`` m and its centre within the field of view
  (``fov_h`` x ``fov_v`` rad about the vehicle's heading and pitch). A detection is the
  centre's range, bearing and elevation with Gaussian noise (``sigma_range`` m +
  ``sigma_range_share`` of the range, ``sigma_bearing``, ``sigma_elevation`` rad) and the
  radius with a relative error ``sigma_radius``; up to ``MAX_FALSE`` false contacts per
  ping (each with probability ``false_rate / MAX_FALSE``) appear uniformly in the field of
  view.
* **Tracker**: one constant-velocity Kalman filter per contact (NED position and
  velocity, white-noise acceleration ``q``), greedy nearest-neighbour association inside a
  99 % chi-square gate; a new track is confirmed by a hit at the next ping or dropped, a
  confirmed one dropped after three misses in the field of view, ``coast`` s without a
  hit or a position variance beyond ``MAX_POS_VAR``. Confirmed tracks are the obstacles
  the controllers see (their filtered position, velocity and mean measured radius).

Every random number is counter-based (:func:`auvctl.kernels.normal`, keyed by the episode
and the ping), and all arithmetic is compiled (numba, no fast-math): the same episode
gives the same contacts on every CPU. Distributions and reasons: docs/scenarios.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from auvctl.kernels import njit, normal, uniform01

SONAR_MODES = ("perfect", "sonar")
MAX_FALSE = 3  # false-contact slots per ping
GATE = 11.345  # chi-square, 3 degrees of freedom, 99 %
MAX_POS_VAR = 75.0  # m^2: a track whose position variance grows beyond this is dropped
# the float parameter vector of the kernels
(P_FOV_H, P_FOV_V, P_RANGE, P_PD, P_SR0, P_SR1, P_SB, P_SE, P_FALSE, P_SRAD, P_Q, P_COAST,
 N_P) = range(13)  # fmt: skip
# per-track state: x (6), P (36), hits, misses, since (s since the last hit), radius, alive,
# confirmed
T_X, T_P, T_HITS, T_MISS, T_SINCE, T_RAD, T_ALIVE, T_CONF, N_T = 0, 6, 42, 43, 44, 45, 46, 47, 48


@dataclass(frozen=True)
class SonarConfig:
    """What the vehicle perceives of the obstacles (SI units, rad, s)."""

    mode: str = "perfect"  # perfect: the true obstacles within the sensing range
    fov_h: float = math.radians(120.0)
    fov_v: float = math.radians(30.0)
    range_max: float = 40.0
    period: float = 0.5
    p_detect: float = 0.9
    sigma_range: float = 0.1
    sigma_range_share: float = 0.01
    sigma_bearing: float = math.radians(1.0)
    sigma_elevation: float = math.radians(2.0)
    false_rate: float = 0.3  # false contacts per ping, on average
    sigma_radius: float = 0.1
    q: float = 0.05  # m^2/s^3, the tracker's white-noise acceleration
    coast: float = 3.0  # s: a confirmed track without a hit for longer is dropped

    def __post_init__(self) -> None:
        if self.mode not in SONAR_MODES:
            raise ValueError(f"sonar mode {self.mode!r}: choose from {', '.join(SONAR_MODES)}")
        try:
            vals = np.array([*self.vector(), self.period], dtype=float)
        except (TypeError, ValueError):
            raise ValueError("sonar: every setting must be a number") from None
        if not np.all(np.isfinite(vals)) or np.any(vals < 0):
            raise ValueError("sonar: every setting must be a finite number >= 0")
        if not (0 < self.fov_h <= 2 * math.pi and 0 < self.fov_v <= math.pi):
            raise ValueError("sonar: fov_h must be in (0, 2 pi] and fov_v in (0, pi] rad")
        if not (self.range_max > 1 and self.period > 0 and self.p_detect <= 1):
            raise ValueError("sonar: range_max must be > 1 m, period > 0 s, p_detect <= 1")
        if not (math.isfinite(self.period) and self.period < 60 and self.q > 0):
            raise ValueError("sonar: period must be below 60 s and q > 0 (m^2/s^3)")
        if self.false_rate > MAX_FALSE:
            raise ValueError(f"sonar: false_rate is at most {MAX_FALSE} contacts per ping")

    @property
    def active(self) -> bool:
        return self.mode == "sonar"

    def vector(self) -> np.ndarray:
        """The kernels' parameter vector."""
        return np.array(
            [self.fov_h, self.fov_v, self.range_max, self.p_detect, self.sigma_range,
             self.sigma_range_share, self.sigma_bearing, self.sigma_elevation,
             self.false_rate, self.sigma_radius, self.q, self.coast]
        )  # fmt: skip


@njit(cache=True)
def _frame(x):  # type: ignore[no-untyped-def]
    return math.cos(x[4]), math.sin(x[4]), math.cos(x[5]), math.sin(x[5])


@njit(cache=True)
def ping(x, pos, radius, active, key, count, p, meas):  # type: ignore[no-untyped-def]
    """One ping of one vehicle (state ``x``) at obstacles ``pos`` (K, 3), ``radius``,
    ``active``: detections as NED centre, radius and position variance (m^2) in ``meas``
    (K + MAX_FALSE, 5); returns how many.  ``key``/``count`` index the noise."""
    cth, sth, cps, sps = _frame(x)
    k = radius.shape[0]
    m = 0
    nz = 4 * (k + MAX_FALSE)
    nkey = key ^ np.uint64(0x9E3779B97F4A7C15)  # the normals' own stream: no shared draws
    for j in range(k + MAX_FALSE):
        if j < k:
            if not active[j]:
                continue
            dx, dy, dz = pos[j, 0] - x[0], pos[j, 1] - x[1], pos[j, 2] - x[2]
            a = cps * dx + sps * dy
            xr, yr, zr = cth * a - sth * dz, -sps * dx + cps * dy, sth * a + cth * dz
            rng = math.sqrt(xr * xr + yr * yr + zr * zr)
            brg, elv = math.atan2(yr, xr), math.atan2(zr, math.hypot(xr, yr))
            seen = rng - radius[j] <= p[P_RANGE] and abs(brg) <= 0.5 * p[P_FOV_H]
            seen = seen and abs(elv) <= 0.5 * p[P_FOV_V]
            if not (seen and uniform01(key, count, 3 * j) < p[P_PD]):
                continue
            rad = radius[j] * max(1.0 + p[P_SRAD] * normal(nkey, count, 4 * j + 3, nz), 0.1)
        else:  # a false contact
            f = j - k
            if not uniform01(key, count, 3 * j) < p[P_FALSE] / MAX_FALSE:
                continue
            rng = 1.0 + (p[P_RANGE] - 1.0) * uniform01(key, count, 3 * j + 1)
            brg = p[P_FOV_H] * (uniform01(key, count, 3 * j + 2) - 0.5)
            elv = p[P_FOV_V] * (uniform01(key, count, 3 * (k + MAX_FALSE) + f) - 0.5)
            rad = 0.5 + 1.5 * uniform01(key, count, 4 * (k + MAX_FALSE) + f)
        sr = p[P_SR0] + p[P_SR1] * rng
        r = rng + sr * normal(nkey, count, 4 * j, nz)
        b = brg + p[P_SB] * normal(nkey, count, 4 * j + 1, nz)
        e = elv + p[P_SE] * normal(nkey, count, 4 * j + 2, nz)
        xr, yr, zr = r * math.cos(e) * math.cos(b), r * math.cos(e) * math.sin(b), r * math.sin(e)
        a = cth * xr + sth * zr  # back from the pitch-yaw frame to NED
        meas[m, 0] = x[0] + cps * a - sps * yr
        meas[m, 1] = x[1] + sps * a + cps * yr
        meas[m, 2] = x[2] - sth * xr + cth * zr
        meas[m, 3] = rad
        meas[m, 4] = sr * sr + r * r * (p[P_SB] * p[P_SB] + p[P_SE] * p[P_SE])
        m += 1
    return m


@njit(cache=True)
def predict(tracks, dt, q):  # type: ignore[no-untyped-def]
    """Constant-velocity prediction of every live track (T, N_T) over ``dt`` s."""
    for t in range(tracks.shape[0]):
        tr = tracks[t]
        if tr[T_ALIVE] == 0.0:
            continue
        for a in range(3):
            tr[T_X + a] += dt * tr[T_X + 3 + a]
        # P <- F P F^T + Q, F = [[I, dt I], [0, I]], per axis pairs (a, a + 3)
        P = tr[T_P : T_P + 36].reshape((6, 6))
        for r in range(3):
            for c in range(6):
                P[r, c] += dt * P[r + 3, c]
        for r in range(6):
            for c in range(3):
                P[r, c] += dt * P[r, c + 3]
        for a in range(3):
            P[a, a] += q * dt * dt * dt / 3.0
            P[a, a + 3] += q * dt * dt / 2.0
            P[a + 3, a] += q * dt * dt / 2.0
            P[a + 3, a + 3] += q * dt
        tr[T_SINCE] += dt


@njit(cache=True)
def _gate_distance(tr, z):  # type: ignore[no-untyped-def]
    """Mahalanobis distance squared of detection ``z`` from track ``tr`` (S = P_pos + R)."""
    P = tr[T_P : T_P + 36].reshape((6, 6))
    s = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            s[r, c] = P[r, c] + (z[4] if r == c else 0.0)
    if not _det3(s) > 0.0:
        return np.inf
    si = _inv3(s)
    d = np.empty(3)
    for a in range(3):
        d[a] = z[a] - tr[T_X + a]
    out = 0.0
    for r in range(3):
        for c in range(3):
            out += d[r] * si[r, c] * d[c]
    return out


@njit(cache=True)
def _det3(s):  # type: ignore[no-untyped-def]
    return (s[0, 0] * (s[1, 1] * s[2, 2] - s[1, 2] * s[1, 2])
            - s[0, 1] * (s[0, 1] * s[2, 2] - s[1, 2] * s[0, 2])
            + s[0, 2] * (s[0, 1] * s[1, 2] - s[1, 1] * s[0, 2]))  # fmt: skip


@njit(cache=True)
def _inv3(s):  # type: ignore[no-untyped-def]
    """Inverse of a symmetric positive-definite 3 x 3 matrix (cofactors)."""
    a, b, c = s[0, 0], s[0, 1], s[0, 2]
    d, e, f = s[1, 1], s[1, 2], s[2, 2]
    co00, co01, co02 = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * co00 + b * co01 + c * co02
    inv = np.empty((3, 3))
    inv[0, 0], inv[0, 1], inv[0, 2] = co00 / det, co01 / det, co02 / det
    inv[1, 0], inv[1, 1], inv[1, 2] = co01 / det, (a * f - c * c) / det, (b * c - a * e) / det
    inv[2, 0], inv[2, 1], inv[2, 2] = co02 / det, (b * c - a * e) / det, (a * d - b * b) / det
    return inv


@njit(cache=True)
def _update(tr, z):  # type: ignore[no-untyped-def]
    """Kalman update of track ``tr`` with the position detection ``z``."""
    P = tr[T_P : T_P + 36].reshape((6, 6))
    s = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            s[r, c] = P[r, c] + (z[4] if r == c else 0.0)
    si = _inv3(s)
    K = np.zeros((6, 3))
    for r in range(6):
        for c in range(3):
            for q in range(3):
                K[r, c] += P[r, q] * si[q, c]
    innov = np.empty(3)
    for a in range(3):
        innov[a] = z[a] - tr[T_X + a]
    for r in range(6):
        for c in range(3):
            tr[T_X + r] += K[r, c] * innov[c]
    new = np.empty((6, 6))
    for r in range(6):
        for c in range(6):
            acc = P[r, c]
            for q in range(3):
                acc -= K[r, q] * P[q, c]
            new[r, c] = acc
    for r in range(6):
        for c in range(6):
            P[r, c] = 0.5 * (new[r, c] + new[c, r])
    n = tr[T_HITS]
    tr[T_RAD] = (tr[T_RAD] * n + z[3]) / (n + 1.0)


@njit(cache=True)
def _in_view(x, tr, p):  # type: ignore[no-untyped-def]
    cth, sth, cps, sps = _frame(x)
    dx, dy, dz = tr[T_X] - x[0], tr[T_X + 1] - x[1], tr[T_X + 2] - x[2]
    a = cps * dx + sps * dy
    xr, yr, zr = cth * a - sth * dz, -sps * dx + cps * dy, sth * a + cth * dz
    rng = math.sqrt(xr * xr + yr * yr + zr * zr)
    inside = rng - tr[T_RAD] <= p[P_RANGE] and abs(math.atan2(yr, xr)) <= 0.5 * p[P_FOV_H]
    return inside and abs(math.atan2(zr, math.hypot(xr, yr))) <= 0.5 * p[P_FOV_V]


@njit(cache=True)
def associate(x, tracks, meas, m, p):  # type: ignore[no-untyped-def]
    """Greedy nearest-neighbour association of ``m`` detections with the live tracks,
    Kalman updates, new tentative tracks for the rest, confirmation and deletion."""
    nt = tracks.shape[0]
    used_t = np.zeros(nt, dtype=np.bool_)
    used_m = np.zeros(m, dtype=np.bool_)
    while True:
        best, bt, bm = GATE, -1, -1
        for t in range(nt):
            if tracks[t, T_ALIVE] == 0.0 or used_t[t]:
                continue
            for j in range(m):
                if not used_m[j]:
                    d = _gate_distance(tracks[t], meas[j])
                    if d < best:
                        best, bt, bm = d, t, j
        if bt < 0:
            break
        _update(tracks[bt], meas[bm])
        tr = tracks[bt]
        tr[T_HITS] += 1.0
        tr[T_MISS] = 0.0
        tr[T_SINCE] = 0.0
        if tr[T_HITS] >= 2.0:
            tr[T_CONF] = 1.0
        used_t[bt], used_m[bm] = True, True
    for t in range(nt):  # misses and deletion
        tr = tracks[t]
        if tr[T_ALIVE] == 0.0 or used_t[t]:
            continue
        if _in_view(x, tr, p):
            tr[T_MISS] += 1.0
        if (
            tr[T_MISS] >= 3.0
            or tr[T_SINCE] > p[P_COAST]
            or (tr[T_CONF] == 0.0 and tr[T_MISS] >= 1.0)
        ):
            tr[T_ALIVE] = 0.0
    for j in range(m):  # new tentative tracks, in free slots
        if used_m[j]:
            continue
        for t in range(nt):
            if tracks[t, T_ALIVE] == 0.0:
                tr = tracks[t]
                tr[:] = 0.0
                tr[T_X], tr[T_X + 1], tr[T_X + 2] = meas[j, 0], meas[j, 1], meas[j, 2]
                P = tr[T_P : T_P + 36].reshape((6, 6))
                for a in range(3):
                    P[a, a] = meas[j, 4]
                    P[a + 3, a + 3] = 1.0  # (1 m/s)^2: the velocity is unknown
                tr[T_RAD], tr[T_HITS], tr[T_ALIVE] = meas[j, 3], 1.0, 1.0
                break


@njit(cache=True)
def perceived(tracks, pos, vel, radius, active):  # type: ignore[no-untyped-def]
    """The confirmed tracks as obstacle arrays (slot t = track t); returns their number."""
    n = 0
    for t in range(tracks.shape[0]):
        ok = tracks[t, T_ALIVE] != 0.0 and tracks[t, T_CONF] != 0.0
        active[t] = ok
        if ok:
            for a in range(3):
                pos[t, a] = tracks[t, T_X + a]
                vel[t, a] = tracks[t, T_X + 3 + a]
            radius[t] = tracks[t, T_RAD]
            n += 1
        else:
            radius[t] = 0.0
            for a in range(3):
                pos[t, a] = 1e6
                vel[t, a] = 0.0
    return n


class Perception:
    """The obstacles N vehicles perceive: the truth (``perfect``) or sonar tracks."""

    #: arrays a snapshot restores (``AUVAvoidCore.snapshot``); none with perfect sensing
    STATE: tuple[str, ...] = ()
    CONSTANTS: tuple[str, ...] = ()

    def __init__(self, cfg: SonarConfig, n: int, slots: int, dt: float) -> None:
        self.cfg, self.active = cfg, cfg.active
        if not self.active:
            return
        self.STATE = ("tracks", "key", "last_ping", "pos", "vel", "radius", "seen")
        self.CONSTANTS = ("_p",)
        self._p = np.array([*cfg.vector(), cfg.period, dt])
        self.every = max(1, round(cfg.period / dt))  # steps between pings
        self.dt = dt
        t = 2 * (slots + MAX_FALSE)  # room for tentative tracks of every detection
        self.tracks = np.zeros((n, t, N_T))
        self.key = np.zeros(n, dtype=np.uint64)
        self.last_ping = np.full(n, -1, dtype=np.int64)
        self.pos = np.full((n, t, 3), 1e6)
        self.vel = np.zeros((n, t, 3))
        self.radius = np.zeros((n, t))
        self.seen = np.zeros((n, t), dtype=bool)
        self._meas = np.zeros((slots + MAX_FALSE, 5))

    def reset(self, i: int, key: int) -> None:
        """Forget environment i's tracks for a new episode (noise keyed by ``key``)."""
        if self.active:
            self.tracks[i] = 0.0
            self.key[i] = np.uint64(key) ^ np.uint64(0x5DEECE66D)  # not the estimator's key
            self.last_ping[i] = -1

    def sense(self, x: np.ndarray, ob: Any, steps: np.ndarray, stepped: bool) -> None:
        """Predict the tracks over a step, ping where one is due, and update the perceived
        obstacles (``pos``, ``vel``, ``radius``, ``seen``)."""
        for i in range(x.shape[0]):
            if stepped:
                predict(self.tracks[i], self.dt, self._p[P_Q])
            s = int(steps[i])
            if s % self.every == 0 and s != self.last_ping[i]:
                m = ping(x[i], ob.pos[i], ob.radius[i], ob.active[i], self.key[i], s, self._p,
                         self._meas)  # fmt: skip
                associate(x[i], self.tracks[i], self._meas, m, self._p)
                self.last_ping[i] = s
            perceived(self.tracks[i], self.pos[i], self.vel[i], self.radius[i], self.seen[i])
