"""The environment's layouts, defined once: outcome codes, reward terms, observation slots
and scales, and the compiled kernel's parameter vectors.

The kernels (:mod:`auvctl.kernels`), the engine (:mod:`auvctl.env.engine`), the wrappers
and the tests import these names; none of them writes a code, an index or a scale of its
own.  Scales reach the kernel at run time in the float parameter vector (``FP_SCALE_*``),
so changing one here takes effect without recompiling.  Codes and slot indices are
compile-time constants of the kernels: numba freezes them when it compiles and does not
notice an edit of this file; :func:`fingerprint` lets the engine notice instead (it
refuses to run a kernel compiled with other constants and says which cache to delete).
The observation table with units is in docs/environment.md.
"""

from __future__ import annotations

import math
import sys
import zlib

# ----------------------------------------------------------------------------- outcomes
#: the episode's outcome, by code (the index); ``running`` while it goes on
OUTCOMES = (
    "running",
    "success",
    "collision",
    "timeout",
    "left_workspace",
    "numerical_failure",
    "invalid_current",
)
RUNNING, SUCCESS, COLLISION, TIMEOUT, LEFT, FAILURE, INVALID_CURRENT = range(len(OUTCOMES))

# ------------------------------------------------------------------------- reward terms
#: reward terms reported separately in ``info["reward_terms"]``; the reward is their sum
REWARD_TERMS = ("goal", "progress", "avoid", "heading", "terminal")
T_GOAL, T_PROGRESS, T_AVOID, T_HEADING, T_TERMINAL = range(len(REWARD_TERMS))

# -------------------------------------------------------------------------- observation
#: the vehicle's part of the observation (frames and scales: docs/environment.md)
AUV_FEATURES = (
    "pos_n",  # position relative to the box centre, NED, / box half-size
    "pos_e",
    "pos_d",
    "roll",  # phi / pi
    "pitch",  # theta / (pi / 2)
    "sin_yaw",
    "cos_yaw",
    "surge",  # u / SCALE_SURGE
    "sway",  # v, w (m/s), p, q, r (rad/s) as they are
    "heave",
    "roll_rate",
    "pitch_rate",
    "yaw_rate",
    "goal_n",  # goal - position, NED, / SCALE_GOAL
    "goal_e",
    "goal_d",
    "goal_distance",  # / SCALE_GOAL
    "goal_elevation",  # beta_g in the pitch-yaw frame / (pi / 2)
    "goal_sin_bearing",
    "goal_cos_bearing",
    "elapsed",  # steps / step limit
)
#: one obstacle slot (nearest detected first; padding slots are all zero)
OBSTACLE_FEATURES = (
    "present",  # 1, or 0 for padding
    "clearance",  # surface clearance / sensing range
    "elevation",  # beta (Eq. 9) / (pi / 2)
    "sin_bearing",  # alpha (Eq. 10)
    "cos_bearing",
    "rel_vel_x",  # obstacle minus AUV ground velocity, pitch-yaw frame, / SCALE_REL_VEL
    "rel_vel_y",
    "rel_vel_z",
    "radius",  # / SCALE_RADIUS
    "risk",  # the selected risk term in [0, 1] (0 with risk_in_obs=False)
)
#: the current at the vehicle, body frame, / SCALE_CURRENT
CURRENT_FEATURES = ("current_u", "current_v", "current_w")

N_AUV, N_OBSF, N_CURRENT = len(AUV_FEATURES), len(OBSTACLE_FEATURES), len(CURRENT_FEATURES)
# offsets the kernel writes by
(
    O_POS,
    _,
    _,
    O_ROLL,
    O_PITCH,
    O_SIN_YAW,
    O_COS_YAW,
    O_SURGE,
    O_SWAY,
    _,
    _,
    _,
    _,
    O_GOAL,
    _,
    _,
    O_GOAL_DIST,
    O_GOAL_ELEV,
    O_GOAL_SIN,
    O_GOAL_COS,
    O_ELAPSED,
) = range(N_AUV)
(S_PRESENT, S_CLEAR, S_ELEV, S_SIN, S_COS, S_RELV, _, _, S_RADIUS, S_RISK) = range(N_OBSF)

SCALE_ROLL = math.pi  # rad
SCALE_PITCH = 0.5 * math.pi  # rad (pitch and elevations)
SCALE_SURGE = 2.0  # m/s
SCALE_GOAL = 100.0  # m
SCALE_REL_VEL = 3.0  # m/s
SCALE_RADIUS = 5.0  # m
SCALE_CURRENT = 0.5  # m/s


def observation_size(k_nearest: int) -> int:
    """Length of the observation vector for ``k_nearest`` obstacle slots."""
    return N_AUV + N_OBSF * k_nearest + N_CURRENT


def observation_names(k_nearest: int) -> tuple[str, ...]:
    """Name of every observation entry, in order (obstacle slots as ``obstacle<s>.<f>``)."""
    slots = tuple(f"obstacle{s}.{f}" for s in range(k_nearest) for f in OBSTACLE_FEATURES)
    return AUV_FEATURES + slots + CURRENT_FEATURES


# ------------------------------------------------------------------ kernel parameters
#: the risk term ids of the kernel (order of :data:`auvctl.risk.RISK_TERMS`)
RISK_IDS = {"cti": 0, "dcpa": 1, "tcpa": 2, "distance": 3}

#: the float parameter vector, by name (packed by ``auvctl.env.engine.kernel_parameters``)
FLOAT_PARAMETERS = (
    "dt",
    "auv_radius",
    "sensing_range",
    "goal_radius",
    "near_radius",
    "lo_x",
    "lo_y",
    "lo_z",
    "hi_x",
    "hi_y",
    "hi_z",
    "k1",
    "k2",
    "k3",
    "rho_safe",
    "rho_max",
    "dcpa_range",
    "tcpa_horizon",
    "tcpa_scale",
    "distance_range",
    "r_goal",
    "r_near",
    "lambda_1",
    "progress",
    "lambda_c",
    "lambda_v",
    "k_v",
    "v_ref",
    "rho_th",
    "lambda_2",
    "r_collision",
    "r_left_workspace",
    "r_numerical_failure",
    "r_timeout",
    "clip",
    "scale_roll",
    "scale_pitch",
    "scale_surge",
    "scale_goal",
    "scale_rel_vel",
    "scale_radius",
    "scale_current",
)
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
    FP_SCALE_ROLL,
    FP_SCALE_PITCH,
    FP_SCALE_SURGE,
    FP_SCALE_GOAL,
    FP_SCALE_REL_VEL,
    FP_SCALE_RADIUS,
    FP_SCALE_CURRENT,
) = range(len(FLOAT_PARAMETERS))
N_FP = len(FLOAT_PARAMETERS)

#: the int parameter vector, by name
INT_PARAMETERS = ("risk", "cti_continuous", "k_nearest", "risk_in_obs", "max_steps")
IP_RISK, IP_CTI_CONT, IP_K_NEAR, IP_RISK_IN_OBS, IP_MAX_STEPS = range(len(INT_PARAMETERS))
N_IP = len(INT_PARAMETERS)


def fingerprint() -> int:
    """A checksum of every integer constant above (codes, indices, sizes): the compiled
    kernel returns the one it was built with, so a stale numba cache is caught."""
    mod = sys.modules[__name__]
    consts = sorted((k, v) for k, v in vars(mod).items() if k.isupper() and type(v) is int)
    return zlib.crc32(repr(consts).encode())
