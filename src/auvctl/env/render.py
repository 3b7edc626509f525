"""Frames of an episode (``render_mode="rgb_array"``): a top view and a side view.

Top (north up, east right) and side (north against depth, down is down) views of the
vehicle with its recent track and heading, the real obstacles (filled), what the vehicle
perceives of them under sonar (dashed) with the sonar's field of view, the goal and the
current at the vehicle (arrow, scaled). Matplotlib's Agg canvas, no display needed.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SIZE = (8.0, 4.0)  # inches; 100 dpi -> 800 x 400 pixels
CURRENT_SCALE = 20.0  # m of arrow per m/s


def render_frame(core: Any, i: int, trail: np.ndarray) -> np.ndarray:
    """An RGB frame (H, W, 3) uint8 of slot ``i`` of ``core`` with the vehicle's ``trail``
    (K, 3) NED m."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=SIZE, dpi=100)
    FigureCanvasAgg(fig)
    top, side = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    info = core.info(i)
    box = core.config.scenario.box
    _view(top, info, trail, (1, 0), (box.y, box.x), "east (m)", "north (m)")
    _view(side, info, trail, (0, 2), (box.x, box.z), "north (m)", "depth (m)")
    side.invert_yaxis()
    if core.perception.active:
        _sonar_cone(top, info, core.config.scenario.sonar)
    fig.suptitle(f"t = {info['t']:.1f} s   {info['outcome']}", fontsize=9)
    fig.tight_layout()
    fig.canvas.draw()
    rgba = np.asarray(fig.canvas.buffer_rgba())
    return np.ascontiguousarray(rgba[..., :3])


def _view(ax: Any, info: dict, trail: np.ndarray, axes: tuple[int, int], lims: tuple,
          xlabel: str, ylabel: str) -> None:  # fmt: skip
    from matplotlib.patches import Circle

    from auvctl.control.base import present

    a, b = axes
    truth = present(info["truth"]["obstacles"])
    for p, r in zip(truth["pos"], truth["radius"], strict=True):
        ax.add_patch(Circle((p[a], p[b]), r, color="0.55", alpha=0.6, lw=0))
    if info["obstacles"] is not info["truth"]["obstacles"]:
        seen = present(info["obstacles"])
        for p, r in zip(seen["pos"], seen["radius"], strict=True):
            ax.add_patch(Circle((p[a], p[b]), r, fill=False, ls="--", ec="tab:orange", lw=1))
    x = info["auv_state"]
    if len(trail):
        ax.plot(trail[:, a], trail[:, b], color="tab:blue", lw=1)
    ax.plot(x[a], x[b], "o", color="tab:blue", ms=4)
    if axes == (1, 0):  # the heading, in the top view
        ax.plot([x[1], x[1] + 4 * math.sin(x[5])], [x[0], x[0] + 4 * math.cos(x[5])], "tab:blue")
    g, c = info["goal"], info["truth"]["current"]
    ax.plot(g[a], g[b], "*", color="tab:green", ms=10)
    tip = (x[a] + CURRENT_SCALE * c[a], x[b] + CURRENT_SCALE * c[b])
    arrow = {"arrowstyle": "->", "color": "tab:cyan"}
    ax.annotate("", xy=tip, xytext=(x[a], x[b]), arrowprops=arrow)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_aspect("equal")
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)


def _sonar_cone(ax: Any, info: dict, sonar: Any) -> None:
    x = info["auv_state"]
    for s in (-0.5, 0.5):
        ang = x[5] + s * sonar.fov_h
        r = sonar.range_max
        ax.plot([x[1], x[1] + r * math.sin(ang)], [x[0], x[0] + r * math.cos(ang)],
                color="tab:orange", lw=0.6, alpha=0.6)  # fmt: skip
