"""The pieces of HDAO's hierarchy (paper Sec. 4.1) as pure array functions.

* Modes: the high level's discrete choice ``e`` routes the low level's reward and is an
  input of the low-level networks (one-hot).
* Subgoals: a bounded relative change of position g (NED, m); the target ``s + g`` stays
  fixed while the vehicle moves, so the remaining subgoal is ``g' = s + g - s'`` (HIRO's
  transition on the position dimensions only).
* The "right" mode (for R_root) is read from the environment's own risk term.
* :func:`smdp_gae` (:mod:`auvctl.training.buffers`): generalised advantage estimation
  where one transition spans ``tau`` environment steps (discount ``gamma ** tau``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from auvctl.training.buffers import smdp_gae

__all__ = [
    "MODES",
    "MODE_WEIGHTS",
    "HierState",
    "advance",
    "begin_macro_step",
    "low_level_context",
    "low_level_reward",
    "remaining_subgoal",
    "right_mode",
    "smdp_gae",
    "subgoal_context",
    "subgoal_target",
]

#: the high level's modes (paper: navigate, avoid, both)
MODES = ("navigate", "avoid", "both")
NAVIGATE, AVOID, BOTH = range(3)

#: weights (navigation, avoidance) of the low-level reward in each mode
MODE_WEIGHTS = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])


def right_mode(risk: np.ndarray, low: float, high: float) -> np.ndarray:
    """The mode the situation calls for, from the largest risk value in [0, 1].

    ``risk <= low``: nothing threatens, navigate; ``risk >= high``: avoid; in between both.
    """
    risk = np.asarray(risk, dtype=float)
    return np.where(risk <= low, NAVIGATE, np.where(risk >= high, AVOID, BOTH))


def remaining_subgoal(target: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """``g' = s + g - s'``: the target ``s + g`` (NED, m) minus the new position (N, 3)."""
    return np.asarray(target) - np.asarray(pos)


def subgoal_target(
    pos: np.ndarray, goal: np.ndarray, raw: np.ndarray, scale: np.ndarray, lead: float
) -> np.ndarray:
    """The subgoal's target position (NED, m) for the high level's raw action (N, 3).

    ``s + lead_step + tanh(raw) * scale``: ``lead_step`` is the step of at most ``lead`` m
    along the line of sight to the goal, so the high level's action is a bounded offset
    from "straight for the goal" (``lead = 0``: a pure offset from the position, as HIRO).
    """
    pos = np.asarray(pos, dtype=np.float64)
    los = np.asarray(goal, dtype=np.float64) - pos
    if lead > 0.0:
        d = np.linalg.norm(los, axis=1, keepdims=True)
        step = los * np.minimum(1.0, lead / np.maximum(d, 1e-9))
    else:
        step = 0.0 * los
    return pos + step + np.tanh(raw) * scale


def subgoal_context(
    target: np.ndarray, pos: np.ndarray, psi: np.ndarray, scale: np.ndarray
) -> np.ndarray:
    """The remaining subgoal in the yaw-rotated frame (forward, right, down), / ``scale``.

    ``target``, ``pos`` (N, 3) NED m; ``psi`` (N,) rad; ``scale`` (3,) m.
    """
    d = remaining_subgoal(target, pos)
    c, s = np.cos(psi), np.sin(psi)
    fwd = c * d[:, 0] + s * d[:, 1]
    right = -s * d[:, 0] + c * d[:, 1]
    return np.stack([fwd, right, d[:, 2]], axis=1) / scale


def low_level_reward(
    terms: dict[str, np.ndarray],
    mode: np.ndarray,
    subgoal_distance: np.ndarray,
    subgoal_heading_error: np.ndarray,
    lambda_subgoal: float,
    lambda_heading: float,
) -> np.ndarray:
    """Per-step low-level reward for each environment (N,).

    ``w_nav (R_goal + R_progress + R_err,subgoal) + w_avoid R_avoid + R_terminal
    - lambda_subgoal |s + g - s'|``, with ``(w_nav, w_avoid)`` from :data:`MODE_WEIGHTS`;
    ``R_err,subgoal = -lambda_heading |bearing of the subgoal target|`` (rad).
    """
    w = MODE_WEIGHTS[np.asarray(mode, dtype=np.int64)]
    nav = terms["goal"] + terms["progress"] - lambda_heading * np.abs(subgoal_heading_error)
    return (
        w[:, 0] * nav
        + w[:, 1] * terms["avoid"]
        + terms["terminal"]
        - lambda_subgoal * np.asarray(subgoal_distance)
    )


@dataclass
class HierState:
    """The high level's bookkeeping of N environments between decisions."""

    need: np.ndarray  # (N,) bool: the high level decides at the next decision
    target: np.ndarray  # (N, 3) subgoal target, NED m
    mode: np.ndarray  # (N,) index into MODES
    k: np.ndarray  # (N,) low-level decisions since the high level decided

    @classmethod
    def new(cls, n: int) -> HierState:
        """Every environment needs a high-level decision."""
        return cls(np.ones(n, bool), np.zeros((n, 3)), np.zeros(n, np.int64), np.zeros(n, np.int64))


def begin_macro_step(
    st: HierState,
    idx: np.ndarray,
    pos: np.ndarray,
    goal: np.ndarray,
    raw_g: np.ndarray,
    mode: np.ndarray,
    scale: np.ndarray,
    lead: float,
) -> None:
    """The high level decided for environments ``idx``: targets from the raw subgoals
    (:func:`subgoal_target`; positions and goals (M, 3) NED m), modes, a new macro step."""
    st.target[idx] = subgoal_target(pos, goal, raw_g, scale, lead)
    st.mode[idx] = mode
    st.k[idx] = 0
    st.need[idx] = False


def low_level_context(st: HierState, x: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """The low level's context (N, 6): remaining subgoal (yaw frame, / ``scale``) and the
    one-hot mode; ``x`` vehicle states (N, 12)."""
    return np.concatenate(
        [subgoal_context(st.target, x[:, :3], x[:, 5], scale), np.eye(len(MODES))[st.mode]],
        axis=1,
    )


def advance(
    st: HierState, pos: np.ndarray, macro_steps: int, reached: float
) -> tuple[np.ndarray, np.ndarray]:
    """One low-level decision was taken and the vehicle is now at ``pos`` (N, 3, NED m):
    returns (the macro step is over: ``macro_steps`` decisions or within ``reached`` m of
    the target, the distance to the target in m)."""
    st.k += 1
    dist = np.linalg.norm(st.target - pos, axis=1)
    return (st.k >= macro_steps) | (dist < reached), dist
