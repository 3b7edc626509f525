"""Standard open-loop manoeuvres on the shared model (turning circle)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from auvctl.model import AUVModel, initial_state
from auvctl.sim.simulator import Simulator


@dataclass(frozen=True)
class TurningCircle:
    """Result of a constant-rudder turn: time series and steady-state figures."""

    t: np.ndarray  # (K,) s
    x: np.ndarray  # (K, 12) state
    yaw_rate_deg_s: float  # steady yaw rate (deg/s), negative = to port
    roll_deg: float  # steady roll angle (deg)
    diameter_m: float  # turning diameter: a circle fitted to the steady track (m)
    diameter_kinematic_m: float  # 2 x speed / |yaw rate| of the steady turn (m)
    speed_m_s: float  # steady surge speed (m/s)


def turning_circle(
    model: AUVModel,
    rudder_deg: float,
    thrust: float = 3.86,
    u0: float = 1.54,
    duration: float = 60.0,
    dt: float = 0.1,
    stern_deg: float = 0.0,
) -> TurningCircle:
    """Constant thrust (N) and rudder (deg) from a straight run at u0 (m/s); the last
    10 s average gives the steady rates, a circle fitted to the second half of the track
    the diameter."""
    sim = Simulator(model, n=1, dt=dt)
    u = np.array([thrust, math.radians(rudder_deg), math.radians(stern_deg)])
    sim.reset(initial_state(u0=u0), u0=u)
    n = round(duration / dt)
    xs = np.empty((n + 1, 12))
    xs[0] = sim.x[0]
    for k in range(1, n + 1):
        x, _ = sim.step(u)
        xs[k] = x[0]
    tail = xs[-round(10.0 / dt) :]
    r = float(np.mean(tail[:, 11]))
    speed = float(np.mean(np.linalg.norm(tail[:, 6:8], axis=1)))
    return TurningCircle(
        t=np.arange(n + 1) * dt,
        x=xs,
        yaw_rate_deg_s=math.degrees(r),
        roll_deg=math.degrees(float(np.mean(tail[:, 3]))),
        diameter_m=2 * fit_circle(*xs[n // 2 :, :2].T),  # the second half: most of a turn
        diameter_kinematic_m=2 * speed / abs(r) if r != 0 else math.inf,
        speed_m_s=speed,
    )


def fit_circle(x: np.ndarray, y: np.ndarray) -> float:
    """Radius (m) of the least-squares circle through the points (Kasa's algebraic fit:
    x^2 + y^2 = a x + b y + c), solved by a fixed-order elimination (no LAPACK)."""
    from auvctl.numerics import identity, solve

    cols = [np.asarray(x, float).tolist(), np.asarray(y, float).tolist(), [1.0] * len(x)]
    rhs = [xi * xi + yi * yi for xi, yi in zip(cols[0], cols[1], strict=True)]
    ata = [[math.fsum(p * q for p, q in zip(ci, cj, strict=True)) for cj in cols] for ci in cols]
    atb = [math.fsum(p * q for p, q in zip(ci, rhs, strict=True)) for ci in cols]
    try:
        inv = solve(ata, identity(3))[0]
    except ArithmeticError:  # a straight track
        return math.inf
    a, b, c = (math.fsum(inv[i][k] * atb[k] for k in range(3)) for i in range(3))
    return math.sqrt(c + 0.25 * (a * a + b * b))
