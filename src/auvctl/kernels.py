"""Compiled per-step kernels of the environment (numba, ``cache=True``).

The environment steps many small arrays (a handful of obstacles per episode); numpy's
per-call overhead would dominate, so the loops live here, compiled once and cached.  The
formulas are those of :mod:`auvctl.risk` and :mod:`auvctl.world.noise`, written per element;
``tests/test_kernels.py`` checks every one against those numpy references.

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

# risk term ids (order of auvctl.risk.RISK_TERMS)
RISK_IDS = {"cti": 0, "dcpa": 1, "tcpa": 2, "distance": 3}

# float parameter vector layout
(
    FP_DT,
    FP_AUV_R,
    FP_SENSE,
    FP_GOAL_R,
    FP_NEAR_R,
    FP_LO_X,
    FP_LO_Y,
    FP_LO_Z,
    FP_HI_X,
    FP_HI_Y,
    FP_HI_Z,
    FP_K1,
    FP_K2,
    FP_K3,
    FP_RHO_SAFE,
    FP_RHO_MAX,
    FP_DCPA_RANGE,
    FP_TCPA_HORIZON,
    FP_TCPA_SCALE,
    FP_DIST_RANGE,
    FP_R_GOAL,
    FP_R_NEAR,
    FP_LAMBDA1,
    FP_PROGRESS,
    FP_LAMBDA_C,
    FP_LAMBDA_V,
    FP_KV,
    FP_VREF,
    FP_RHO_TH,
    FP_LAMBDA2,
    FP_R_COLL,
    FP_R_LEFT,
    FP_R_FAIL,
    FP_R_TIMEOUT,
    FP_CLIP,
    N_FP,
) = range(36)
# int parameter vector layout
IP_RISK, IP_CTI_CONT, IP_K_NEAR, IP_RISK_IN_OBS, IP_MAX_STEPS, N_IP = range(6)

N_AUV = 21
N_OBSF = 10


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
):  # type: ignore[no-untyped-def]
    """Random-walk headings, move, reflect at the walls (in place)."""
    n, k = radius.shape
    sq = math.sqrt(dt)
    for i in range(n):
        st = step_count[i]
        for j in range(k):
            heading[i, j] += sigma_h[i, 0] * sq * normal(key[i], st, j, 2 * k)
            e = elev[i, j] + sigma_e[i, 0] * sq * normal(key[i], st, k + j, 2 * k)
            elev[i, j] = min(max(e, -elev_max[i, 0]), elev_max[i, 0])
            if not active[i, j] or speed[i, j] <= 0.0:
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
def cti_scalar(rho, beta, alpha, k1, k2, k3, rho_safe, rho_max, continuous):  # type: ignore[no-untyped-def]
    """Scalar twin of :func:`auvctl.risk.cti`."""
    ang = k2 * abs(beta) + k3 * abs(alpha)
    if not continuous:
        if rho > rho_max:
            return 0.0
        if rho <= rho_safe:
            return 1.0
        return math.exp(-(k1 * rho + ang))
    s = min(max((rho - rho_safe) / (rho_max - rho_safe), 0.0), 1.0)
    return math.exp(-(k1 * max(rho - rho_safe, 0.0) + s * ang)) * (1.0 - s * s * s)


@njit(cache=True)
def risk_scalar(rid, clearance, beta, alpha, dcpa, tcpa, fp, cont):  # type: ignore[no-untyped-def]
    """Scalar twin of the risk terms of :data:`auvctl.risk.RISK_TERMS` (by id)."""
    if rid == 0:
        return cti_scalar(
            clearance,
            beta,
            alpha,
            fp[FP_K1],
            fp[FP_K2],
            fp[FP_K3],
            fp[FP_RHO_SAFE],
            fp[FP_RHO_MAX],
            cont,
        )
    approaching = tcpa >= 0.0 and tcpa <= fp[FP_TCPA_HORIZON]
    if rid == 1:
        if not approaching:
            return 0.0
        return min(max(1.0 - max(dcpa, 0.0) / fp[FP_DCPA_RANGE], 0.0), 1.0)
    if rid == 2:
        if not approaching:
            return 0.0
        return math.exp(-max(tcpa, 0.0) / fp[FP_TCPA_SCALE])
    return min(max(1.0 - max(clearance, 0.0) / fp[FP_DIST_RANGE], 0.0), 1.0)


@njit(cache=True)
def env_evaluate(
    x,
    vc,
    vc_valid,
    status,
    obs_pos,
    obs_vel,
    obs_r,
    active,
    goal,
    los0,
    prev_dist,
    steps,
    fp,
    ip,
    obs,
    reward,
    terms,
    outcome,
    min_clear,
    risk_max,
    goal_dist,
    clearance,
    risk,
    done,
    stepped,
    cti_max,
):  # type: ignore[no-untyped-def]
    """Geometry, risk, observation, reward terms and outcome of every environment.

    ``cti_max`` (N,) gets the continuous CTI of the most threatening detected obstacle,
    whatever risk term the observation uses, so every method is scored on one scale.
    Writes ``obs`` (N, D), ``reward`` (N,), ``terms`` (N, 5: goal, progress, avoid, heading,
    terminal), ``outcome`` (N,: engine codes), ``min_clear``, ``risk_max``, ``goal_dist`` (N,),
    ``clearance`` and ``risk`` (N, K), ``done`` (N, 2: terminated, truncated).  With
    ``stepped`` true the progress term uses and then updates ``prev_dist``.
    Layout of ``obs``: docs/environment.md.
    """
    n, kmax = obs_r.shape
    rid, cont, knear = ip[IP_RISK], ip[IP_CTI_CONT] != 0, ip[IP_K_NEAR]
    auv_r, sense = fp[FP_AUV_R], fp[FP_SENSE]
    clip = fp[FP_CLIP]
    cx = 0.5 * (fp[FP_LO_X] + fp[FP_HI_X])
    cy = 0.5 * (fp[FP_LO_Y] + fp[FP_HI_Y])
    cz = 0.5 * (fp[FP_LO_Z] + fp[FP_HI_Z])
    hx = 0.5 * (fp[FP_HI_X] - fp[FP_LO_X])
    hy = 0.5 * (fp[FP_HI_Y] - fp[FP_LO_Y])
    hz = 0.5 * (fp[FP_HI_Z] - fp[FP_LO_Z])
    alpha_k = np.empty(kmax)
    beta_k = np.empty(kmax)
    rv = np.empty((kmax, 3))
    order = np.empty(kmax, dtype=np.int64)
    for i in range(n):
        px, py, pz = x[i, 0], x[i, 1], x[i, 2]
        phi, th, psi = x[i, 3], x[i, 4], x[i, 5]
        u, v, w = x[i, 6], x[i, 7], x[i, 8]
        cphi, sphi = math.cos(phi), math.sin(phi)
        cth, sth = math.cos(th), math.sin(th)
        cps, sps = math.cos(psi), math.sin(psi)
        r00, r01, r02 = cps * cth, -sps * cphi + cps * sth * sphi, sps * sphi + cps * cphi * sth
        r10, r11, r12 = sps * cth, cps * cphi + sphi * sth * sps, -cps * sphi + sth * sps * cphi
        r20, r21, r22 = -sth, cth * sphi, cth * cphi
        vn0 = r00 * u + r01 * v + r02 * w
        vn1 = r10 * u + r11 * v + r12 * w
        vn2 = r20 * u + r21 * v + r22 * w
        # obstacles
        mc = np.inf
        rmax = 0.0
        cmax = 0.0
        closing_max = 0.0
        for j in range(kmax):
            risk[i, j] = 0.0
            if not active[i, j]:
                clearance[i, j] = np.inf
                continue
            dx = obs_pos[i, j, 0] - px
            dy = obs_pos[i, j, 1] - py
            dz = obs_pos[i, j, 2] - pz
            a = cps * dx + sps * dy
            xr, yr, zr = cth * a - sth * dz, -sps * dx + cps * dy, sth * a + cth * dz
            hor = math.hypot(xr, yr)
            dist = math.sqrt(hor * hor + zr * zr)
            rsum = obs_r[i, j] + auv_r
            c = dist - rsum
            clearance[i, j] = c
            beta_k[j] = math.atan2(zr, hor)
            alpha_k[j] = math.atan2(yr, xr)
            wx = obs_vel[i, j, 0] - vn0
            wy = obs_vel[i, j, 1] - vn1
            wz = obs_vel[i, j, 2] - vn2
            aw = cps * wx + sps * wy
            rv[j, 0], rv[j, 1], rv[j, 2] = (
                cth * aw - sth * wz,
                -sps * wx + cps * wy,
                sth * aw + cth * wz,
            )
            if c < mc:
                mc = c
            if c <= sense:
                v2 = wx * wx + wy * wy + wz * wz
                rdv = dx * wx + dy * wy + dz * wz
                if v2 >= 1e-12:
                    tcpa = -rdv / v2
                else:
                    tcpa = 0.0
                tt = max(tcpa, 0.0)
                ex, ey, ez = dx + wx * tt, dy + wy * tt, dz + wz * tt
                dcpa = math.sqrt(ex * ex + ey * ey + ez * ez) - rsum
                rk = risk_scalar(rid, c, beta_k[j], alpha_k[j], dcpa, tcpa, fp, cont)
                ck = cti_scalar(
                    c,
                    beta_k[j],
                    alpha_k[j],
                    fp[FP_K1],
                    fp[FP_K2],
                    fp[FP_K3],
                    fp[FP_RHO_SAFE],
                    fp[FP_RHO_MAX],
                    True,
                )
                if ck > cmax:
                    cmax = ck
                risk[i, j] = rk
                if rk > rmax:
                    rmax = rk
                vcl = -rdv / max(dist, 1e-9)
                if c < fp[FP_RHO_TH] and vcl > 0.0:
                    val = fp[FP_KV] * vcl / fp[FP_VREF]
                    if val > closing_max:
                        closing_max = val
        min_clear[i] = mc
        risk_max[i] = rmax
        cti_max[i] = cmax
        # goal
        gx, gy, gz = goal[i, 0] - px, goal[i, 1] - py, goal[i, 2] - pz
        gd = math.sqrt(gx * gx + gy * gy + gz * gz)
        goal_dist[i] = gd
        ga = cps * gx + sps * gy
        gxr, gyr, gzr = cth * ga - sth * gz, -sps * gx + cps * gy, sth * ga + cth * gz
        g_beta = math.atan2(gzr, math.hypot(gxr, gyr))
        g_alpha = math.atan2(gyr, gxr)
        # observation: AUV part
        o = obs[i]
        o[0], o[1], o[2] = (px - cx) / hx, (py - cy) / hy, (pz - cz) / hz
        o[3], o[4] = phi / math.pi, th / (0.5 * math.pi)
        o[5], o[6] = sps, cps
        o[7] = u / 2.0
        o[8], o[9], o[10], o[11], o[12] = v, w, x[i, 9], x[i, 10], x[i, 11]
        o[13], o[14], o[15] = gx / 100.0, gy / 100.0, gz / 100.0
        o[16] = gd / 100.0
        o[17] = g_beta / (0.5 * math.pi)
        o[18], o[19] = math.sin(g_alpha), math.cos(g_alpha)
        o[20] = (steps[i] + 0.0) / ip[IP_MAX_STEPS]
        # k nearest detected obstacles (stable insertion sort by clearance)
        m = 0
        for j in range(kmax):
            if clearance[i, j] <= sense:
                p = m
                while p > 0 and clearance[i, order[p - 1]] > clearance[i, j]:
                    order[p] = order[p - 1]
                    p -= 1
                order[p] = j
                m += 1
        for s in range(knear):
            b = N_AUV + N_OBSF * s
            if s < m:
                j = order[s]
                o[b] = 1.0
                o[b + 1] = clearance[i, j] / sense
                o[b + 2] = beta_k[j] / (0.5 * math.pi)
                o[b + 3] = math.sin(alpha_k[j])
                o[b + 4] = math.cos(alpha_k[j])
                o[b + 5], o[b + 6], o[b + 7] = rv[j, 0] / 3.0, rv[j, 1] / 3.0, rv[j, 2] / 3.0
                o[b + 8] = obs_r[i, j] / 5.0
                o[b + 9] = risk[i, j] if ip[IP_RISK_IN_OBS] != 0 else 0.0
            else:
                for q in range(N_OBSF):
                    o[b + q] = 0.0
        b = N_AUV + N_OBSF * knear
        o[b] = (r00 * vc[i, 0] + r10 * vc[i, 1] + r20 * vc[i, 2]) / 0.5
        o[b + 1] = (r01 * vc[i, 0] + r11 * vc[i, 1] + r21 * vc[i, 2]) / 0.5
        o[b + 2] = (r02 * vc[i, 0] + r12 * vc[i, 1] + r22 * vc[i, 2]) / 0.5
        for q in range(o.shape[0]):
            o[q] = min(max(o[q], -clip), clip)
        # reward terms
        if gd <= fp[FP_GOAL_R]:
            r_goal = fp[FP_R_GOAL]
        elif gd <= fp[FP_NEAR_R]:
            r_goal = fp[FP_R_NEAR]
        else:
            r_goal = -fp[FP_LAMBDA1] * gd
        r_prog = fp[FP_PROGRESS] * (prev_dist[i] - gd) if stepped else 0.0
        if stepped:
            prev_dist[i] = gd
        r_avoid = -fp[FP_LAMBDA_C] * rmax - fp[FP_LAMBDA_V] * closing_max
        err = (los0[i] - psi + math.pi) % TWO_PI - math.pi
        r_err = -fp[FP_LAMBDA2] * abs(err)
        # outcome: failure > collision > left workspace > invalid current > success
        oc = 0
        if gd <= fp[FP_GOAL_R]:
            oc = 1
        if not vc_valid[i]:
            oc = 6
        if (
            px < fp[FP_LO_X]
            or px > fp[FP_HI_X]
            or py < fp[FP_LO_Y]
            or py > fp[FP_HI_Y]
            or pz < fp[FP_LO_Z]
            or pz > fp[FP_HI_Z]
        ):
            oc = 4
        if mc < 0.0:
            oc = 2
        if status[i] != 0:
            oc = 5
        if oc == 0 and steps[i] >= ip[IP_MAX_STEPS]:
            oc = 3
        r_term = 0.0
        if oc == 2:
            r_term = fp[FP_R_COLL]
        elif oc == 4 or oc == 6:
            r_term = fp[FP_R_LEFT]
        elif oc == 5:
            r_term = fp[FP_R_FAIL]
        elif oc == 3:
            r_term = fp[FP_R_TIMEOUT]
        outcome[i] = oc
        done[i, 0] = oc != 0 and oc != 3
        done[i, 1] = oc == 3
        terms[i, 0], terms[i, 1], terms[i, 2], terms[i, 3], terms[i, 4] = (
            r_goal,
            r_prog,
            r_avoid,
            r_err,
            r_term,
        )
        reward[i] = r_goal + r_prog + r_avoid + r_err + r_term


@njit(cache=True)
def advance_clock(t, steps, dt):  # type: ignore[no-untyped-def]
    """``steps += 1``, ``t = steps dt`` for every environment (no drift from summing dt)."""
    for i in range(t.shape[0]):
        steps[i] += 1
        t[i] = steps[i] * dt
