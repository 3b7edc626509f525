"""Compiled per-step kernels of the world (numba, ``cache=True``): noise, obstacle motion,
currents, action mapping and the clock.  The environment's evaluation (geometry, sensing,
risk, observation, reward, outcome) is :mod:`auvctl.env.evaluate`.

The environment steps many small arrays (a handful of obstacles per episode); numpy's
per-call overhead would dominate, so the loops live here, compiled once and cached.  The
noise is :mod:`auvctl.world.noise` written per element; ``tests/test_kernels.py`` checks
it against that numpy reference.

Without numba (``AUVCTL_NO_NUMBA=1`` or not installed) the same functions run as plain
Python: identical results, much slower.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:  # pragma: no cover - exercised by whichever environment runs the tests
    if os.environ.get("AUVCTL_NO_NUMBA"):
        raise ImportError
    from auvctl.safeio import guard_numba_cache

    guard_numba_cache()  # before numba loads any cached (pickled) kernel
    from numba import njit

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def njit(*args, **kwargs):  # type: ignore[no-untyped-def]
        if args and callable(args[0]):
            return args[0]
        return lambda f: f


_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_MIX = np.uint64(0x100000001B3)
_INV53 = 1.0 / float(1 << 53)
TWO_PI = 2.0 * math.pi


@njit(cache=True)
def _splitmix64(z):  # type: ignore[no-untyped-def]
    z = z + _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    return z ^ (z >> np.uint64(31))


@njit(cache=True)
def uniform01(key, step, idx):  # type: ignore[no-untyped-def]
    """Scalar twin of :func:`auvctl.world.noise.uniform01`."""
    mixed = np.uint64(idx) + np.uint64(step) * _MIX
    z = _splitmix64(np.uint64(key) ^ _splitmix64(mixed))
    return (float(z >> np.uint64(11)) + 0.5) * _INV53


@njit(cache=True)
def normal(key, step, j, m):  # type: ignore[no-untyped-def]
    """Element j of :func:`auvctl.world.noise.normal` (key, step, m)."""
    u1 = uniform01(key, step, j)
    u2 = uniform01(key, step, m + j)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


@njit(cache=True)
def _set_velocity(vel, speed, heading, elev, i, j):  # type: ignore[no-untyped-def]
    ce = math.cos(elev[i, j])
    vel[i, j, 0] = speed[i, j] * ce * math.cos(heading[i, j])
    vel[i, j, 1] = speed[i, j] * ce * math.sin(heading[i, j])
    vel[i, j, 2] = speed[i, j] * math.sin(elev[i, j])


@njit(cache=True)
def obstacles_step(
    pos,
    vel,
    radius,
    active,
    speed,
    heading,
    elev,
    sigma_h,
    sigma_e,
    elev_max,
    key,
    step_count,
    lo,
    hi,
    dt,
    pursue,
    turn_rate,
    pursuit_range,
    target,
):  # type: ignore[no-untyped-def]
    """Random-walk headings, move, reflect at the walls (in place).  A pursuer
    (``pursue[i, j]``) within ``pursuit_range[i, 0]`` m of ``target[i]`` (the vehicle, NED
    m) turns toward it at ``turn_rate[i, 0]`` rad/s instead of walking at random."""
    n, k = radius.shape
    sq = math.sqrt(dt)
    for i in range(n):
        st = step_count[i]
        for j in range(k):
            moving = active[i, j] and speed[i, j] > 0.0
            if not (moving and pursue[i, j] and _near(pos, target, i, j, pursuit_range[i, 0])):
                heading[i, j] += sigma_h[i, 0] * sq * normal(key[i], st, j, 2 * k)
                e = elev[i, j] + sigma_e[i, 0] * sq * normal(key[i], st, k + j, 2 * k)
                elev[i, j] = min(max(e, -elev_max[i, 0]), elev_max[i, 0])
            else:  # a pursuer in reach turns toward the vehicle (counter-based noise: skipping
                # a draw shifts no other)
                _steer(heading, elev, pos, target, i, j, turn_rate[i, 0] * dt, elev_max[i, 0])
            if not moving:
                vel[i, j, 0] = vel[i, j, 1] = vel[i, j, 2] = 0.0
                continue
            _set_velocity(vel, speed, heading, elev, i, j)
            hit = False
            for a in range(3):
                pos[i, j, a] += vel[i, j, a] * dt
                lo_a = lo[a] + radius[i, j]
                hi_a = hi[a] - radius[i, j]
                if pos[i, j, a] < lo_a or pos[i, j, a] > hi_a:
                    bound = lo_a if pos[i, j, a] < lo_a else hi_a
                    pos[i, j, a] = 2.0 * bound - pos[i, j, a]
                    hit = True
                    if a == 0:  # mirror the direction in the wall
                        heading[i, j] = math.pi - heading[i, j]
                    elif a == 1:
                        heading[i, j] = -heading[i, j]
                    else:
                        elev[i, j] = -elev[i, j]
            if hit:
                heading[i, j] = (heading[i, j] + math.pi) % TWO_PI - math.pi
                _set_velocity(vel, speed, heading, elev, i, j)
        step_count[i] += 1


@njit(cache=True)
def _near(pos, target, i, j, reach):  # type: ignore[no-untyped-def]
    """Obstacle j of environment i is within ``reach`` m of ``target[i]``."""
    dx = target[i, 0] - pos[i, j, 0]
    dy = target[i, 1] - pos[i, j, 1]
    dz = target[i, 2] - pos[i, j, 2]
    return dx * dx + dy * dy + dz * dz <= reach * reach


@njit(cache=True)
def _steer(heading, elev, pos, target, i, j, max_turn, elev_max):  # type: ignore[no-untyped-def]
    """Turn obstacle j of environment i toward ``target[i]`` by at most ``max_turn`` rad
    in heading and in elevation (the elevation within +-``elev_max``)."""
    dx = target[i, 0] - pos[i, j, 0]
    dy = target[i, 1] - pos[i, j, 1]
    dz = target[i, 2] - pos[i, j, 2]
    err = (math.atan2(dy, dx) - heading[i, j] + math.pi) % TWO_PI - math.pi
    heading[i, j] += min(max(err, -max_turn), max_turn)
    want = min(max(math.atan2(dz, math.hypot(dx, dy)), -elev_max), elev_max)
    elev[i, j] += min(max(want - elev[i, j], -max_turn), max_turn)


@njit(cache=True)
def synthetic_sample(
    pos,
    t,
    centre,
    gamma,
    core2,
    drift,
    shear,
    tide,
    tide_phase,
    gm,
    depth_decay,
    z_ref,
    tide_period,
    out,
):  # type: ignore[no-untyped-def]
    """:class:`auvctl.world.currents.SyntheticCurrent` velocity (NED m/s) into ``out``."""
    for i in range(pos.shape[0]):
        rx = pos[i, 0] - centre[i, 0]
        ry = pos[i, 1] - centre[i, 1]
        r2 = rx * rx + ry * ry
        if r2 < 1e-12:
            shape = 1.0 / core2[i]
        else:
            shape = -math.expm1(-r2 / core2[i]) / r2
        z = max(pos[i, 2], 0.0)
        kk = gamma[i] / TWO_PI * shape * math.exp(-z / depth_decay)
        f = 1.0 + shear[i] * (z - z_ref)
        s = math.sin(TWO_PI * t[i] / tide_period + tide_phase[i])
        out[i, 0] = -kk * ry + drift[i, 0] * f + tide[i, 0] * s + gm[i, 0]
        out[i, 1] = kk * rx + drift[i, 1] * f + tide[i, 1] * s + gm[i, 1]
        out[i, 2] = drift[i, 2] * f + tide[i, 2] * s + gm[i, 2]


@njit(cache=True)
def gauss_markov_advance(gm, sigma, a, key, step_count):  # type: ignore[no-untyped-def]
    """Exact first-order Gauss-Markov update of ``gm`` (N, 3) in place."""
    s = math.sqrt(1.0 - a * a)
    for i in range(gm.shape[0]):
        for c in range(3):
            gm[i, c] = gm[i, c] * a + sigma[c] * s * normal(key[i], step_count[i], c, 3)
        step_count[i] += 1


@njit(cache=True)
def map_action(action, lo, hi, out):  # type: ignore[no-untyped-def]
    """Normalised actions (N, 3) -> actuator commands ``out``: finite values clipped to
    [-1, 1], then ``lo + (a + 1) / 2 (hi - lo)``.  Returns the flat index of the first NaN
    or infinity, or -1."""
    n = action.shape[0]
    for i in range(n):
        for c in range(3):
            a = action[i, c]
            if not abs(a) <= 1.7976931348623157e308:  # NaN or +-inf
                return i * 3 + c
            a = min(max(a, -1.0), 1.0)
            out[i, c] = lo[c] + (a + 1.0) * 0.5 * (hi[c] - lo[c])
    return -1


@njit(cache=True)
def advance_clock(t, steps, dt):  # type: ignore[no-untyped-def]
    """``steps += 1``, ``t = steps dt`` for every environment (no drift from summing dt)."""
    for i in range(t.shape[0]):
        steps[i] += 1
        t[i] = steps[i] * dt
