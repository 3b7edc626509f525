"""The environment's per-step evaluation, compiled (numba, ``cache=True``), in five parts.

1. **geometry**: the vehicle's frame, and per obstacle the surface clearance, the relative
   elevation and bearing (paper Eqs. 9-10), the relative velocity, DCPA and TCPA;
2. **sensing**: which obstacles the vehicle detects (today: clearance within the sensing
   range, no occlusion) and their order, nearest first;
3. **risk**: the selected risk term of every detected obstacle (:mod:`auvctl.risk`);
4. **observation**: the vehicle's features, the k nearest obstacle slots and the current;
5. **reward** terms and the **outcome**.

:func:`env_evaluate` runs them for every environment.  Codes, term order, slot indices,
scales and the parameter vectors come from :mod:`auvctl.env.layout`; the formulas are those
of :mod:`auvctl.risk` written per element (``tests/test_kernels.py`` checks them).
"""

from __future__ import annotations

import math

import numpy as np

from auvctl.env import layout as L
from auvctl.kernels import TWO_PI, njit

#: the layout this module's kernels are compiled with (a compile-time constant to numba)
LAYOUT_KEY = L.fingerprint()


@njit(cache=True)
def compiled_layout_key():  # type: ignore[no-untyped-def]
    """The :data:`LAYOUT_KEY` frozen into the compiled (possibly cached) kernels."""
    return LAYOUT_KEY


def check_compiled_layout() -> None:
    """Refuse kernels compiled (and cached) with another layout than today's."""
    if compiled_layout_key() != LAYOUT_KEY:
        raise RuntimeError(
            "the compiled environment kernels were built with another auvctl.env.layout; "
            f"delete {__file__.rsplit('/', 1)[0]}/__pycache__/evaluate.* and run again"
        )


# ---------------------------------------------------------------------------- geometry


@njit(cache=True)
def body_frame(x):  # type: ignore[no-untyped-def]
    """Rotation body -> NED (row-major 9-tuple) of state ``x`` (phi, theta, psi at 3-5)."""
    cphi, sphi = math.cos(x[3]), math.sin(x[3])
    cth, sth = math.cos(x[4]), math.sin(x[4])
    cps, sps = math.cos(x[5]), math.sin(x[5])
    return (
        cps * cth,
        -sps * cphi + cps * sth * sphi,
        sps * sphi + cps * cphi * sth,
        sps * cth,
        cps * cphi + sphi * sth * sps,
        -cps * sphi + sth * sps * cphi,
        -sth,
        cth * sphi,
        cth * cphi,
    )


@njit(cache=True)
def pitch_yaw(dx, dy, dz, cth, sth, cps, sps):  # type: ignore[no-untyped-def]
    """A NED vector in the vehicle's pitch-yaw frame (roll ignored, as Eqs. 9-10)."""
    a = cps * dx + sps * dy
    return cth * a - sth * dz, -sps * dx + cps * dy, sth * a + cth * dz


@njit(cache=True)
def obstacle_geometry(i, x, vn, obs_pos, obs_vel, obs_r, active, auv_r, clearance, g):  # type: ignore[no-untyped-def]
    """Per obstacle j of environment i: ``clearance[i, j]`` (m, inf if inactive) and in
    ``g[j]``: elevation beta, bearing alpha (rad), relative velocity (pitch-yaw frame, m/s),
    NED relative position and velocity, centre distance, sum of radii (m)."""
    cth, sth = math.cos(x[4]), math.sin(x[4])
    cps, sps = math.cos(x[5]), math.sin(x[5])
    for j in range(obs_r.shape[1]):
        if not active[i, j]:
            clearance[i, j] = np.inf
            continue
        dx = obs_pos[i, j, 0] - x[0]
        dy = obs_pos[i, j, 1] - x[1]
        dz = obs_pos[i, j, 2] - x[2]
        xr, yr, zr = pitch_yaw(dx, dy, dz, cth, sth, cps, sps)
        hor = math.hypot(xr, yr)
        dist = math.sqrt(hor * hor + zr * zr)
        rsum = obs_r[i, j] + auv_r
        clearance[i, j] = dist - rsum
        wx = obs_vel[i, j, 0] - vn[0]
        wy = obs_vel[i, j, 1] - vn[1]
        wz = obs_vel[i, j, 2] - vn[2]
        g[j, G_BETA] = math.atan2(zr, hor)
        g[j, G_ALPHA] = math.atan2(yr, xr)
        g[j, G_RV], g[j, G_RV + 1], g[j, G_RV + 2] = pitch_yaw(wx, wy, wz, cth, sth, cps, sps)
        g[j, G_D], g[j, G_D + 1], g[j, G_D + 2] = dx, dy, dz
        g[j, G_W], g[j, G_W + 1], g[j, G_W + 2] = wx, wy, wz
        g[j, G_DIST], g[j, G_RSUM] = dist, rsum


#: columns of the per-obstacle geometry scratch ``g`` (K, N_G)
G_BETA, G_ALPHA, G_RV, G_D, G_W, G_DIST, G_RSUM, N_G = 0, 1, 2, 5, 8, 11, 12, 13


@njit(cache=True)
def closest_approach(g, j):  # type: ignore[no-untyped-def]
    """(DCPA surface distance m, TCPA s, range rate term r.w) of obstacle j's geometry."""
    dx, dy, dz = g[j, G_D], g[j, G_D + 1], g[j, G_D + 2]
    wx, wy, wz = g[j, G_W], g[j, G_W + 1], g[j, G_W + 2]
    v2 = wx * wx + wy * wy + wz * wz
    rdv = dx * wx + dy * wy + dz * wz
    tcpa = -rdv / v2 if v2 >= 1e-12 else 0.0
    tt = max(tcpa, 0.0)
    ex, ey, ez = dx + wx * tt, dy + wy * tt, dz + wz * tt
    return math.sqrt(ex * ex + ey * ey + ez * ez) - g[j, G_RSUM], tcpa, rdv


# ----------------------------------------------------------------------------- sensing


@njit(cache=True)
def detect(i, clearance, sense, order):  # type: ignore[no-untyped-def]
    """Detected obstacles of environment i (clearance <= ``sense`` m) into ``order``,
    nearest first (stable insertion sort); returns how many."""
    m = 0
    for j in range(clearance.shape[1]):
        if clearance[i, j] <= sense:
            p = m
            while p > 0 and clearance[i, order[p - 1]] > clearance[i, j]:
                order[p] = order[p - 1]
                p -= 1
            order[p] = j
            m += 1
    return m


# -------------------------------------------------------------------------------- risk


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
def cti_of(rho, beta, alpha, fp, continuous):  # type: ignore[no-untyped-def]
    """:func:`cti_scalar` with the coefficients of the float parameter vector ``fp``."""
    k1, k2, k3 = fp[L.FP_K1], fp[L.FP_K2], fp[L.FP_K3]
    return cti_scalar(rho, beta, alpha, k1, k2, k3, fp[L.FP_RHO_SAFE], fp[L.FP_RHO_MAX], continuous)


@njit(cache=True)
def risk_scalar(rid, clearance, beta, alpha, dcpa, tcpa, fp, cont):  # type: ignore[no-untyped-def]
    """Scalar twin of the risk terms of :data:`auvctl.risk.RISK_TERMS` (by id)."""
    if rid == 0:
        return cti_of(clearance, beta, alpha, fp, cont)
    approaching = tcpa >= 0.0 and tcpa <= fp[L.FP_TCPA_HORIZON]
    if rid == 1:
        if not approaching:
            return 0.0
        return min(max(1.0 - max(dcpa, 0.0) / fp[L.FP_DCPA_RANGE], 0.0), 1.0)
    if rid == 2:
        if not approaching:
            return 0.0
        return math.exp(-max(tcpa, 0.0) / fp[L.FP_TCPA_SCALE])
    return min(max(1.0 - max(clearance, 0.0) / fp[L.FP_DIST_RANGE], 0.0), 1.0)


@njit(cache=True)
def assess(i, clearance, g, fp, ip, risk):  # type: ignore[no-untyped-def]
    """Risk of every obstacle of environment i within the sensing range into ``risk[i]``;
    returns (largest risk, largest continuous CTI, largest closing-speed term)."""
    rid, cont = ip[L.IP_RISK], ip[L.IP_CTI_CONT] != 0
    rmax = cmax = closing_max = 0.0
    for j in range(clearance.shape[1]):
        risk[i, j] = 0.0
        c = clearance[i, j]
        if not c <= fp[L.FP_SENSE]:
            continue
        dcpa, tcpa, rdv = closest_approach(g, j)
        beta, alpha = g[j, G_BETA], g[j, G_ALPHA]
        rk = risk_scalar(rid, c, beta, alpha, dcpa, tcpa, fp, cont)
        ck = cti_of(c, beta, alpha, fp, True)
        if ck > cmax:
            cmax = ck
        risk[i, j] = rk
        if rk > rmax:
            rmax = rk
        vcl = -rdv / max(g[j, G_DIST], 1e-9)
        if c < fp[L.FP_RHO_TH] and vcl > 0.0:
            val = fp[L.FP_KV] * vcl / fp[L.FP_VREF]
            if val > closing_max:
                closing_max = val
    return rmax, cmax, closing_max


# ------------------------------------------------------------------------- observation


@njit(cache=True)
def observe_vehicle(o, x, goal_rel, gd, steps, fp, ip):  # type: ignore[no-untyped-def]
    """The vehicle's features (layout ``AUV_FEATURES``) into ``o``."""
    th, psi = x[4], x[5]
    cth, sth, cps, sps = math.cos(th), math.sin(th), math.cos(psi), math.sin(psi)
    for a in range(3):
        lo, hi = fp[L.FP_LO_X + a], fp[L.FP_HI_X + a]
        o[L.O_POS + a] = (x[a] - 0.5 * (lo + hi)) / (0.5 * (hi - lo))
    o[L.O_ROLL], o[L.O_PITCH] = x[3] / fp[L.FP_SCALE_ROLL], th / fp[L.FP_SCALE_PITCH]
    o[L.O_SIN_YAW], o[L.O_COS_YAW] = sps, cps
    o[L.O_SURGE] = x[6] / fp[L.FP_SCALE_SURGE]
    for a in range(5):  # v, w, p, q, r as they are
        o[L.O_SWAY + a] = x[7 + a]
    for a in range(3):
        o[L.O_GOAL + a] = goal_rel[a] / fp[L.FP_SCALE_GOAL]
    o[L.O_GOAL_DIST] = gd / fp[L.FP_SCALE_GOAL]
    gxr, gyr, gzr = pitch_yaw(goal_rel[0], goal_rel[1], goal_rel[2], cth, sth, cps, sps)
    g_alpha = math.atan2(gyr, gxr)
    o[L.O_GOAL_ELEV] = math.atan2(gzr, math.hypot(gxr, gyr)) / fp[L.FP_SCALE_PITCH]
    o[L.O_GOAL_SIN], o[L.O_GOAL_COS] = math.sin(g_alpha), math.cos(g_alpha)
    o[L.O_ELAPSED] = (steps + 0.0) / ip[L.IP_MAX_STEPS]


@njit(cache=True)
def observe_obstacles(o, i, order, m, clearance, g, obs_r, risk, fp, ip):  # type: ignore[no-untyped-def]
    """The k nearest detected obstacles (``order[:m]``) into their slots of ``o``;
    padding slots all zero."""
    for s in range(ip[L.IP_K_NEAR]):
        b = L.N_AUV + L.N_OBSF * s
        if s >= m:
            for q in range(L.N_OBSF):
                o[b + q] = 0.0
            continue
        j = order[s]
        o[b + L.S_PRESENT] = 1.0
        o[b + L.S_CLEAR] = clearance[i, j] / fp[L.FP_SENSE]
        o[b + L.S_ELEV] = g[j, G_BETA] / fp[L.FP_SCALE_PITCH]
        o[b + L.S_SIN] = math.sin(g[j, G_ALPHA])
        o[b + L.S_COS] = math.cos(g[j, G_ALPHA])
        for a in range(3):
            o[b + L.S_RELV + a] = g[j, G_RV + a] / fp[L.FP_SCALE_REL_VEL]
        o[b + L.S_RADIUS] = obs_r[i, j] / fp[L.FP_SCALE_RADIUS]
        o[b + L.S_RISK] = risk[i, j] if ip[L.IP_RISK_IN_OBS] != 0 else 0.0


@njit(cache=True)
def observe_current(o, b, rot, vc, fp):  # type: ignore[no-untyped-def]
    """The current (NED m/s) in the body frame, / ``SCALE_CURRENT``, into ``o[b:b + 3]``."""
    for a in range(3):
        body = rot[a] * vc[0] + rot[3 + a] * vc[1] + rot[6 + a] * vc[2]
        o[b + a] = body / fp[L.FP_SCALE_CURRENT]


# ------------------------------------------------------------------- reward and outcome


@njit(cache=True)
def outcome_code(x, gd, mc, vc_valid, status, steps, fp, ip):  # type: ignore[no-untyped-def]
    """The outcome code (layout ``OUTCOMES``): failure > collision > left workspace >
    invalid current > success; timeout only when nothing else ended the episode."""
    oc = L.RUNNING
    if gd <= fp[L.FP_GOAL_R]:
        oc = L.SUCCESS
    if not vc_valid:
        oc = L.INVALID_CURRENT
    for a in range(3):
        if x[a] < fp[L.FP_LO_X + a] or x[a] > fp[L.FP_HI_X + a]:
            oc = L.LEFT
    if mc < 0.0:
        oc = L.COLLISION
    if status != 0:
        oc = L.FAILURE
    if oc == L.RUNNING and steps >= ip[L.IP_MAX_STEPS]:
        oc = L.TIMEOUT
    return oc


@njit(cache=True)
def reward_terms(t, gd, progress, rmax, closing_max, heading_err, oc, fp):  # type: ignore[no-untyped-def]
    """The reward terms (layout ``REWARD_TERMS``) into ``t``; returns their sum."""
    if gd <= fp[L.FP_GOAL_R]:
        t[L.T_GOAL] = fp[L.FP_R_GOAL]
    elif gd <= fp[L.FP_NEAR_R]:
        t[L.T_GOAL] = fp[L.FP_R_NEAR]
    else:
        t[L.T_GOAL] = -fp[L.FP_LAMBDA1] * gd
    t[L.T_PROGRESS] = progress
    t[L.T_AVOID] = -fp[L.FP_LAMBDA_C] * rmax - fp[L.FP_LAMBDA_V] * closing_max
    t[L.T_HEADING] = -fp[L.FP_LAMBDA2] * abs(heading_err)
    r_term = 0.0
    if oc == L.COLLISION:
        r_term = fp[L.FP_R_COLL]
    elif oc == L.LEFT or oc == L.INVALID_CURRENT:
        r_term = fp[L.FP_R_LEFT]
    elif oc == L.FAILURE:
        r_term = fp[L.FP_R_FAIL]
    elif oc == L.TIMEOUT:
        r_term = fp[L.FP_R_TIMEOUT]
    t[L.T_TERMINAL] = r_term
    return t[L.T_GOAL] + t[L.T_PROGRESS] + t[L.T_AVOID] + t[L.T_HEADING] + t[L.T_TERMINAL]


# ------------------------------------------------------------------------- composition


@njit(cache=True)
def env_evaluate(x, vc, vc_valid, status, obstacles, episode, fp, ip, out, stepped):  # type: ignore[no-untyped-def]
    """Geometry, sensing, risk, observation, reward terms and outcome of every environment.

    ``obstacles`` = (pos (N, K, 3), vel (N, K, 3), radius (N, K), active (N, K)), NED m and
    m/s; ``episode`` = (goal (N, 3), los0 (N,), prev_dist (N,), steps (N,)); ``out`` =
    (obs (N, D), reward (N,), terms (N, 5), outcome (N,), min_clear, risk_max, cti_max,
    goal_dist (N,), clearance (N, K), risk (N, K), done (N, 2: terminated, truncated)).
    ``cti_max`` gets the continuous CTI of the most threatening detected obstacle, whatever
    the risk term, so every method is scored on one scale.  With ``stepped`` the progress
    term uses and then updates ``prev_dist``.
    """
    obs_pos, obs_vel, obs_r, active = obstacles
    goal, los0, prev_dist, steps = episode
    obs, reward, terms, outcome, min_clear, risk_max, cti_max, goal_dist = out[:8]
    clearance, risk, done = out[8:]
    n, kmax = obs_r.shape
    g = np.empty((kmax, N_G))
    order = np.empty(kmax, dtype=np.int64)
    vn = np.empty(3)
    gr = np.empty(3)
    clip = fp[L.FP_CLIP]
    for i in range(n):
        xi = x[i]
        rot = body_frame(xi)
        for a in range(3):
            vn[a] = rot[3 * a] * xi[6] + rot[3 * a + 1] * xi[7] + rot[3 * a + 2] * xi[8]
        obstacle_geometry(i, xi, vn, obs_pos, obs_vel, obs_r, active, fp[L.FP_AUV_R], clearance, g)
        mc = np.inf
        for j in range(kmax):
            if clearance[i, j] < mc:
                mc = clearance[i, j]
        min_clear[i] = mc
        risk_max[i], cti_max[i], closing_max = assess(i, clearance, g, fp, ip, risk)
        for a in range(3):
            gr[a] = goal[i, a] - xi[a]
        gd = math.sqrt(gr[0] * gr[0] + gr[1] * gr[1] + gr[2] * gr[2])
        goal_dist[i] = gd
        o = obs[i]
        observe_vehicle(o, xi, gr, gd, steps[i], fp, ip)
        m = detect(i, clearance, fp[L.FP_SENSE], order)
        observe_obstacles(o, i, order, m, clearance, g, obs_r, risk, fp, ip)
        observe_current(o, L.N_AUV + L.N_OBSF * ip[L.IP_K_NEAR], rot, vc[i], fp)
        for q in range(o.shape[0]):
            o[q] = min(max(o[q], -clip), clip)
        progress = fp[L.FP_PROGRESS] * (prev_dist[i] - gd) if stepped else 0.0
        if stepped:
            prev_dist[i] = gd
        oc = outcome_code(xi, gd, mc, vc_valid[i], status[i], steps[i], fp, ip)
        err = (los0[i] - xi[5] + math.pi) % TWO_PI - math.pi
        reward[i] = reward_terms(terms[i], gd, progress, risk_max[i], closing_max, err, oc, fp)
        outcome[i] = oc
        done[i, 0] = oc != L.RUNNING and oc != L.TIMEOUT
        done[i, 1] = oc == L.TIMEOUT
