"""An interactive 3-D view of a compare folder's saved trajectories (plotly; optional).

``auvctl report DIR --html`` writes ``DIR/trajectories_3d.html``: one scene per scenario
(its first saved run), every method's path, the start and goal, and the obstacles where
they were at the start (spheres) with their tracks (thin lines). Depth points down.
plotly's script is written beside it (``DIR/plotly.min.js``), so the page needs no network.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError
from auvctl.evaluation import paper


def _sphere(c: np.ndarray, r: float, n: int = 12) -> tuple[np.ndarray, ...]:
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(0, np.pi, n))
    return (c[0] + r * np.cos(u) * np.sin(v), c[1] + r * np.sin(u) * np.sin(v),
            c[2] + r * np.cos(v))  # fmt: skip


def _world(go: Any, d: Any, legend: bool) -> list:
    """Obstacles (spheres at the start, thin tracks), start and goal of one episode."""
    out = []
    for j, r in enumerate(d["obstacle_radius"]):
        p = d["obstacle_pos"][:, j]
        x, y, z = _sphere(p[0], float(r))
        out.append(go.Surface(x=y, y=x, z=z, showscale=False, opacity=0.35,
                              colorscale="Greys", hoverinfo="skip"))  # fmt: skip
        out.append(go.Scatter3d(x=p[:, 1], y=p[:, 0], z=p[:, 2], mode="lines", showlegend=False,
                                line={"color": "grey", "width": 1}, hoverinfo="skip"))  # fmt: skip
    for name, q, sym in (("start", d["start"], "circle"), ("goal", d["goal"], "diamond")):
        mk = {"size": 5, "symbol": sym, "color": "green"}
        out.append(go.Scatter3d(x=[q[1]], y=[q[0]], z=[q[2]], mode="markers", marker=mk,
                                name=name, showlegend=legend))  # fmt: skip
    return out


def write_html(folder: Path) -> Path:
    """Write ``folder/trajectories_3d.html``; UserError without plotly or trajectories."""
    try:
        import plotly.graph_objects as go
        from plotly.subplots import make_subplots
    except ImportError:
        raise UserError("--html needs plotly: pip install 'auvctl[html]'") from None
    root = Path(folder) / "trajectories"
    runs: dict[str, dict[str, Path]] = {}
    for f in sorted(root.glob("*/*/run*.npz")):
        method, scen = f.parent.parent.name, f.parent.name
        runs.setdefault(scen, {}).setdefault(method, f)  # the first saved run
    if not runs:
        raise UserError(f"{root} holds no trajectories (compare --trajectories N saves them)")
    order = [s for s in paper.SCENARIO_LABELS if s in runs]
    scens = order + sorted(set(runs) - set(order))
    titles = [paper.SCENARIO_LABELS.get(s, s) for s in scens]
    specs = [[{"type": "scene"}] * len(scens)]
    fig = make_subplots(rows=1, cols=len(scens), specs=specs, subplot_titles=titles)
    for col, s in enumerate(scens, 1):
        for k, (m, f) in enumerate(runs[s].items()):
            d = np.load(f)
            traces = _world(go, d, legend=col == 1) if k == 0 else []  # one world per scene
            x = d["x"]
            label = paper.LABELS.get(m, m)
            traces.append(go.Scatter3d(x=x[:, 1], y=x[:, 0], z=x[:, 2], mode="lines",
                                       line={"width": 4}, legendgroup=m, name=label,
                                       showlegend=col == 1))  # fmt: skip
            for t in traces:
                fig.add_trace(t, row=1, col=col)
    for i in range(1, len(scens) + 1):
        key = "scene" if i == 1 else f"scene{i}"
        fig.layout[key].update(xaxis_title="east (m)", yaxis_title="north (m)",
                               zaxis_title="depth (m)", zaxis_autorange="reversed",
                               aspectmode="data")  # fmt: skip
    out = Path(folder) / "trajectories_3d.html"
    # plotly.min.js beside the file, not from a CDN: the view works offline
    fig.write_html(out, include_plotlyjs="directory")
    return out
