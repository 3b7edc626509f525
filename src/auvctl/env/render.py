"""Frames of an episode (``render_mode="rgb_array"``): a top view and a side view.

Top (north up, east right) and side (north against depth, down is down) views of the
vehicle with its recent track and heading, the real obstacles (filled), what the vehicle
perceives of them under sonar (dashed) with the sonar's field of view, the goal and the
current at the vehicle (arrow, scaled). Matplotlib's Agg canvas, no display needed.

:class:`FrameRenderer` lays the figure out once (axes, ticks, labels: a saved
background) and per frame only moves the artists that change and draws those over the
background (blitting): a few ms per 800 x 400 frame instead of a new figure's ~0.4 s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

SIZE = (8.0, 4.0)  # inches; 100 dpi -> 800 x 400 pixels
CURRENT_SCALE = 20.0  # m of arrow per m/s
#: the two views: (horizontal, vertical) state axes, labels
VIEWS = (((1, 0), "east (m)", "north (m)"), ((0, 2), "north (m)", "depth (m)"))


class FrameRenderer:
    """One figure for every frame of an environment's core (same box and sensing)."""

    def __init__(self, core: Any) -> None:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        self.fig = Figure(figsize=SIZE, dpi=100)
        self.canvas = FigureCanvasAgg(self.fig)
        box = core.config.scenario.box
        lims = ((box.y, box.x), (box.x, box.z))
        self.axes = [self.fig.add_subplot(1, 2, k + 1) for k in range(2)]
        self.sonar = core.config.scenario.sonar if core.perception.active else None
        for ax, (_, xlabel, ylabel), lim in zip(self.axes, VIEWS, lims, strict=True):
            ax.set_xlim(*lim[0])
            ax.set_ylim(*lim[1])
            ax.set_aspect("equal")
            ax.set_xlabel(xlabel, fontsize=8)
            ax.set_ylabel(ylabel, fontsize=8)
            ax.tick_params(labelsize=7)
        self.axes[1].invert_yaxis()
        self.fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.95))  # the top 5 %: the title line
        self.canvas.draw()
        self.title = _TitleLine()
        self.background = self.canvas.copy_from_bbox(self.fig.bbox)
        self.artists = [self._artists(ax) for ax in self.axes]

    @staticmethod
    def _artists(ax: Any) -> dict[str, Any]:
        from matplotlib.collections import PathCollection

        truth = PathCollection([], facecolor="0.55", alpha=0.6, linewidth=0,
                               transform=ax.transData)  # fmt: skip
        seen = PathCollection([], facecolor="none", edgecolor="tab:orange", linestyle="--",
                              linewidth=1, transform=ax.transData)  # fmt: skip
        ax.add_collection(truth, autolim=False)
        ax.add_collection(seen, autolim=False)
        (trail,) = ax.plot([], [], color="tab:blue", lw=1)
        (auv,) = ax.plot([], [], "o", color="tab:blue", ms=4)
        (heading,) = ax.plot([], [], color="tab:blue")
        (goal,) = ax.plot([], [], "*", color="tab:green", ms=10)
        (arrow,) = ax.plot([], [], color="tab:cyan", lw=1)  # shaft and head: one line
        cone = [ax.plot([], [], color="tab:orange", lw=0.6, alpha=0.6)[0] for _ in range(2)]
        return {"truth": truth, "seen": seen, "trail": trail, "auv": auv, "heading": heading,
                "goal": goal, "arrow": arrow, "cone": cone}  # fmt: skip

    def frame(self, core: Any, i: int, trail: np.ndarray) -> np.ndarray:
        """The RGB frame (H, W, 3) uint8 of slot ``i`` with the vehicle's ``trail`` (K, 3)
        NED m."""
        info = core.info(i)
        self.canvas.restore_region(self.background)
        for ax, art, (axes, _, _) in zip(self.axes, self.artists, VIEWS, strict=True):
            self._update(art, info, trail, axes)
            for a in (art["truth"], art["seen"], art["trail"], art["heading"], art["auv"],
                      art["goal"], art["arrow"], *art["cone"]):  # fmt: skip
                if a.get_visible():
                    ax.draw_artist(a)
        rgb = np.ascontiguousarray(np.asarray(self.canvas.buffer_rgba())[..., :3])
        self.title.draw(rgb, f"t = {info['t']:.1f} s   {info['outcome']}")
        return rgb

    def _update(self, art: dict[str, Any], info: dict, trail: np.ndarray,
                axes: tuple[int, int]) -> None:  # fmt: skip
        from auvctl.control.base import present

        a, b = axes
        truth = present(info["truth"]["obstacles"])
        art["truth"].set_paths(_circles(truth["pos"][:, [a, b]], truth["radius"]))
        perceived = info["obstacles"] is not info["truth"]["obstacles"]
        if perceived:
            seen = present(info["obstacles"])
            art["seen"].set_paths(_circles(seen["pos"][:, [a, b]], seen["radius"]))
        art["seen"].set_visible(perceived)
        x = info["auv_state"]
        art["trail"].set_data(trail[:, a], trail[:, b])
        art["auv"].set_data([x[a]], [x[b]])
        top = axes == (1, 0)
        art["heading"].set_visible(top)
        if top:  # the heading, in the top view
            art["heading"].set_data([x[1], x[1] + 4 * math.sin(x[5])],
                                    [x[0], x[0] + 4 * math.cos(x[5])])  # fmt: skip
        g, c = info["goal"], info["truth"]["current"]
        art["goal"].set_data([g[a]], [g[b]])
        art["arrow"].set_data(*_arrow(x[a], x[b], CURRENT_SCALE * c[a], CURRENT_SCALE * c[b]))
        for s, line in zip((-0.5, 0.5), art["cone"], strict=True):
            line.set_visible(top and self.sonar is not None)
            if top and self.sonar is not None:
                ang, r = x[5] + s * self.sonar.fov_h, self.sonar.range_max
                line.set_data([x[1], x[1] + r * math.sin(ang)], [x[0], x[0] + r * math.cos(ang)])


class _TitleLine:
    """A line of black text centred at the top of a frame, rasterised by FreeType
    directly (matplotlib's own font and size 9 at 100 dpi, as a suptitle would be)."""

    def __init__(self) -> None:
        from matplotlib import font_manager
        from matplotlib.ft2font import FT2Font

        self.font = FT2Font(font_manager.findfont(font_manager.FontProperties(size=9)))

    def draw(self, rgb: np.ndarray, text: str, top: int = 5) -> None:
        """Darken ``rgb`` (H, W, 3) uint8, in place, by the glyphs of ``text``."""
        f = self.font
        f.set_size(9, 100)
        f.set_text(text, 0.0)
        f.draw_glyphs_to_bitmap(antialiased=True)
        ink = np.asarray(f.get_image())[: rgb.shape[0] - top, : rgb.shape[1]]
        h, w = ink.shape
        x = (rgb.shape[1] - w) // 2
        patch = rgb[top : top + h, x : x + w]
        keep = (255 - ink.astype(np.uint16))[..., None]
        patch[...] = (patch * keep // 255).astype(np.uint8)


def _circles(centres: np.ndarray, radii: np.ndarray) -> list[Any]:
    """Closed circle paths (data units) of ``centres`` (K, 2) and ``radii`` (K,)."""
    from matplotlib.path import Path

    unit = Path.unit_circle()
    return [Path(unit.vertices * r + c, unit.codes) for c, r in zip(centres, radii, strict=True)]


def _arrow(x: float, y: float, dx: float, dy: float) -> tuple[list[float], list[float]]:
    """An arrow from (x, y) along (dx, dy) as one polyline: shaft, a gap, the head."""
    n = math.hypot(dx, dy)
    if n == 0.0:
        return [x], [y]
    h = min(3.0, 0.4 * n)  # head length, m
    ux, uy = dx / n, dy / n
    tx, ty = x + dx, y + dy
    lx, ly = tx - h * (ux * 0.87 - uy * 0.5), ty - h * (uy * 0.87 + ux * 0.5)
    rx, ry = tx - h * (ux * 0.87 + uy * 0.5), ty - h * (uy * 0.87 - ux * 0.5)
    return [x, tx, math.nan, lx, tx, rx], [y, ty, math.nan, ly, ty, ry]


def render_frame(core: Any, i: int, trail: np.ndarray) -> np.ndarray:
    """An RGB frame (H, W, 3) uint8 of slot ``i`` of ``core`` with the vehicle's ``trail``
    (K, 3) NED m (a new figure: for many frames keep a :class:`FrameRenderer`)."""
    return FrameRenderer(core).frame(core, i, trail)
