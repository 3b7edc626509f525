"""Tables and figures of the robustness tier (:mod:`.robustness`) from its compare folders.

Per sweep, level and method, pooled over the scenarios: Avoid % [Wilson 95 %], the mean
closest clearance over successful runs [bootstrap 95 %] and the mean mission time; paired
exact McNemar tests of every method against RMPC on the same episodes (scenario, run) at
every level.  Writes ``robustness.csv``, ``robustness_paired.csv``, ``robustness.md`` and
``robustness.png`` / ``.pdf`` (success and clearance against level, with bands).
"""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.evaluation import paper
from auvctl.evaluation.episodes import read_run_json
from auvctl.evaluation.registry import split_seed
from auvctl.evaluation.report import _seed, load_episodes, method_colours
from auvctl.evaluation.robustness import SWEEPS, Sweep, level_folder
from auvctl.evaluation.stats import bootstrap_mean_ci, mcnemar_exact, wilson_interval

COLUMNS = (
    "sweep",
    "level",
    "method",
    "n",
    "successes",
    "avoid_pct",
    "avoid_lo",
    "avoid_hi",
    "min_dis_mean",
    "min_dis_lo",
    "min_dis_hi",
    "time_mean",
)
PAIRED_COLUMNS = ("sweep", "level", "method", "reference", "n_paired", "success_diff_pct", "p",
                  "p_holm", "verdict")  # fmt: skip
REFERENCE = "rmpc"
ALPHA = 0.05


def _cell(sweep: str, level: str, method: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    n, succ = len(rows), [r for r in rows if r["success"]]
    lo, hi = wilson_interval(len(succ), n)
    md = np.array([r["min_dis_m"] for r in succ], float)
    md = md[np.isfinite(md)]
    ci = bootstrap_mean_ci(md, seed=_seed(sweep, level, method)) if md.size else (
        np.nan, np.nan)  # fmt: skip
    t = np.array([r["time_s"] for r in succ], float)
    return {
        "sweep": sweep,
        "level": level,
        "method": method,
        "n": n,
        "successes": len(succ),
        "avoid_pct": 100.0 * len(succ) / n,
        "avoid_lo": 100.0 * lo,
        "avoid_hi": 100.0 * hi,
        "min_dis_mean": float(md.mean()) if md.size else np.nan,
        "min_dis_lo": ci[0],
        "min_dis_hi": ci[1],
        "time_mean": float(t.mean()) if t.size else np.nan,
    }


def _paired(sweep: str, level: str, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    by = {(r["method"], r["scenario"], r["run"]): bool(r["success"]) for r in rows}
    methods = list(dict.fromkeys(r["method"] for r in rows))
    if REFERENCE not in methods:
        return []
    out = []
    for m in methods:
        if m == REFERENCE:
            continue
        keys = sorted(k[1:] for k in by if k[0] == m and (REFERENCE, *k[1:]) in by)
        a = np.array([by[(m, *k)] for k in keys])
        b = np.array([by[(REFERENCE, *k)] for k in keys])
        out.append(
            {
                "sweep": sweep,
                "level": level,
                "method": m,
                "reference": REFERENCE,
                "n_paired": len(keys),
                "success_diff_pct": 100.0 * (a.mean() - b.mean()) if keys else np.nan,
                "p": mcnemar_exact(a, b) if keys else np.nan,
            }
        )
    return out


def _complete(folder: Path) -> bool:
    """Whether ``folder`` holds every episode its run.json asks for (runs x scenarios x
    methods): a level still running, or interrupted, is left out of the report."""
    if not (folder / "episodes.csv").exists() or not (folder / "run.json").exists():
        return False
    meta = read_run_json(folder / "run.json")
    want = int(meta.get("runs", 0)) * len(meta.get("scenarios", {})) * len(meta.get("methods", []))
    return want > 0 and len(load_episodes(folder)) >= want


def missing_levels(out: Path, sweeps: list[Sweep]) -> list[str]:
    """``sweep level`` of every built-in level without a complete folder under ``out``."""
    return [f"{sw.name} {lab}" for sw in sweeps for i, lab in enumerate(sw.labels)
            if not _complete(level_folder(out, sw, i))]  # fmt: skip


def collect(out: Path, sweeps: list[Sweep]) -> tuple[list[dict], list[dict], dict[str, Any]]:
    """Summary rows, paired rows and the runs' settings of every level found under ``out``.

    Within a sweep only the episodes (method, scenario, run) that every level holds count,
    so the levels compare the same episodes even where a shared folder (``nominal``) holds
    more runs from another invocation."""
    cells, paired, meta = [], [], {}
    for sw in sweeps:
        folders = {lab: level_folder(out, sw, i) for i, lab in enumerate(sw.labels)}
        folders = {lab: f for lab, f in folders.items() if _complete(f)}
        if all(f.name == "nominal" and f.parent == out for f in folders.values()):
            continue  # not run: only the folder every sweep shares
        levels = {lab: load_episodes(f) for lab, f in folders.items()}
        if not meta:
            meta = json.loads((next(iter(folders.values())) / "run.json").read_text())
        keys = [{(r["method"], r["scenario"], r["run"]) for r in rows} for rows in levels.values()]
        common = set.intersection(*keys)
        for label, rows in levels.items():
            rows = [r for r in rows if (r["method"], r["scenario"], r["run"]) in common]
            for m in dict.fromkeys(r["method"] for r in rows):
                cells.append(_cell(sw.name, label, m, [r for r in rows if r["method"] == m]))
            paired += _paired(sw.name, label, rows)
    return cells, holm_within_sweeps(paired), meta


def holm_within_sweeps(paired: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Holm's correction (statsmodels) over every comparison of a sweep; each row gets
    ``p_holm`` and a three-valued ``verdict``: better / worse than RMPC, or inconclusive."""
    from statsmodels.stats.multitest import multipletests

    out = [dict(p) for p in paired]
    for sweep in dict.fromkeys(p["sweep"] for p in out):
        idx = [i for i, p in enumerate(out) if p["sweep"] == sweep and np.isfinite(p["p"])]
        adj = (
            multipletests([out[i]["p"] for i in idx], alpha=ALPHA, method="holm")[1] if idx else []
        )
        for i, q in zip(idx, adj, strict=True):
            d = out[i]["success_diff_pct"]
            out[i]["p_holm"] = float(q)
            out[i]["verdict"] = ("better" if d > 0 else "worse") if q < ALPHA else "inconclusive"
    for p in out:
        p.setdefault("p_holm", np.nan)
        p.setdefault("verdict", "inconclusive")
    return out


def _write(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow([f"{v:.6g}" if isinstance(v, float) else v for v in (r[c] for c in columns)])


def _figure(cells: list[dict], sweeps: list[Sweep], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = [sw for sw in sweeps if any(c["sweep"] == sw.name for c in cells)]
    if not shown:
        return
    fig, axes = plt.subplots(2, len(shown), figsize=(3.2 * len(shown), 5.6), squeeze=False)
    methods = [m for m in dict.fromkeys(c["method"] for c in cells) if split_seed(m)[1] is None]
    colours = method_colours(methods)
    for j, sw in enumerate(shown):
        x = np.arange(len(sw.labels))
        for m in methods:
            got = {c["level"]: c for c in cells if c["sweep"] == sw.name and c["method"] == m}
            if not got:
                continue
            col = [got.get(lab) for lab in sw.labels]
            xs = [i for i, c in zip(x, col, strict=True) if c]
            cs = [c for c in col if c]
            kw = {"color": colours[m], "label": paper.LABELS.get(m, m)}
            ax = axes[0, j]
            ax.plot(xs, [c["avoid_pct"] for c in cs], marker="o", ms=3, lw=1.2, **kw)
            ax.fill_between(xs, [c["avoid_lo"] for c in cs], [c["avoid_hi"] for c in cs],
                            color=colours[m], alpha=0.12, lw=0)  # fmt: skip
            ax = axes[1, j]
            ax.plot(xs, [c["min_dis_mean"] for c in cs], marker="o", ms=3, lw=1.2, **kw)
            ax.fill_between(xs, [c["min_dis_lo"] for c in cs], [c["min_dis_hi"] for c in cs],
                            color=colours[m], alpha=0.12, lw=0)  # fmt: skip
        for row, ylab in ((0, "Avoid % [Wilson 95 %]"), (1, "closest clearance m (successes)")):
            ax = axes[row, j]
            ax.set_xticks(x, sw.labels)
            ax.grid(alpha=0.3)
            if j == 0:
                ax.set_ylabel(ylab)
        axes[0, j].set_title(sw.name)
        axes[1, j].set_xlabel(sw.axis)
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    for ext in ("png", "pdf"):
        fig.savefig(out / f"robustness.{ext}", dpi=150)
    plt.close(fig)


def _markdown(cells: list[dict], paired: list[dict], meta: dict[str, Any]) -> str:
    md = [
        "# Robustness tier",
        "",
        f"Base seed {meta.get('base_seed', '?')}, {meta.get('runs', '?')} runs per scenario "
        "and level, the same episodes at every level and for every method. Cells: Avoid % "
        "pooled over the scenarios [Wilson 95 %]; closest clearance (m, mean over successful "
        f"runs). `*`: differs from RMPC by a paired exact McNemar test (p < {ALPHA}).",
        "",
    ]
    signs = {"better": "+", "worse": "-"}
    mark = {(p["sweep"], p["level"], p["method"]): signs.get(p["verdict"], "") for p in paired}
    for name in dict.fromkeys(c["sweep"] for c in cells):
        levels = list(dict.fromkeys(c["level"] for c in cells if c["sweep"] == name))
        md += [f"## {name}", "", "| method | " + " | ".join(levels) + " |",
               "|---|" + "---|" * len(levels)]  # fmt: skip
        for m in dict.fromkeys(c["method"] for c in cells if c["sweep"] == name):
            if split_seed(m)[1] is not None:  # training seeds: the section below
                continue
            row = []
            for lev in levels:
                c = next((c for c in cells if (c["sweep"], c["level"], c["method"]) ==
                          (name, lev, m)), None)  # fmt: skip
                if c is None:
                    row.append("not run")
                    continue
                star = mark.get((name, lev, m), "")
                clear = "-" if np.isnan(c["min_dis_mean"]) else f"{c['min_dis_mean']:.2f} m"
                ci = f"[{c['avoid_lo']:.0f}, {c['avoid_hi']:.0f}]"
                row.append(f"{c['avoid_pct']:.0f}{star} {ci}; {clear}")
            md.append(f"| {paper.LABELS.get(m, m)} | " + " | ".join(row) + " |")
        md.append("")
    return "\n".join(md + _across_seeds(cells))


def _across_seeds(cells: list[dict]) -> list[str]:
    """Per sweep and level, every training seed's Avoid % of each learned method with
    several seeds in the folders (``METHOD-seedS``), and the median seed."""
    fams: dict[str, set[int]] = {}
    for c in cells:
        base, seed = split_seed(c["method"])
        if seed is not None:
            fams.setdefault(base, set()).add(seed)
    fams = {b: sorted(s) for b, s in fams.items() if len(s) >= 2}
    if not fams:
        return []
    md = ["## Across training seeds", "",
          "Avoid % of every training seed (`METHOD-seedS`, pooled over the scenarios) and, "
          "after the arrow, the median seed.", ""]  # fmt: skip
    for name in dict.fromkeys(c["sweep"] for c in cells):
        levels = list(dict.fromkeys(c["level"] for c in cells if c["sweep"] == name))
        got = {(c["level"], c["method"]): c["avoid_pct"] for c in cells if c["sweep"] == name}
        rows = []
        for base, seeds in fams.items():
            vals = [[got.get((lev, f"{base}-seed{s}")) for s in seeds] for lev in levels]
            if not any(v is not None for col in vals for v in col):
                continue
            row = []
            for col in vals:
                have = [v for v in col if v is not None]
                row.append(
                    "not run"
                    if len(have) < len(col)
                    else ", ".join(f"{v:.0f}" for v in have) + f" -> {np.median(have):.0f}"
                )
            rows.append(f"| {paper.LABELS.get(base, base)} ({len(seeds)} seeds) | "
                        + " | ".join(row) + " |")  # fmt: skip
        if rows:
            md += [f"### {name}", "", "| method | " + " | ".join(levels) + " |",
                   "|---|" + "---|" * len(levels), *rows, ""]  # fmt: skip
    return md


def write_robustness_report(out: Path, sweeps: list[Sweep] | None = None) -> int:
    """Write the tier's tables and figure into ``out``; returns the number of cells."""
    out = Path(out)
    sweeps = sweeps or list(SWEEPS.values())
    cells, paired, meta = collect(out, sweeps)
    if not cells:
        return 0
    _write(out / "robustness.csv", COLUMNS, cells)
    _write(out / "robustness_paired.csv", PAIRED_COLUMNS, paired)
    md = _markdown(cells, paired, meta)
    gone = missing_levels(out, sweeps)
    if gone:
        md = md.replace(
            "\n\n",
            "\n\n**Not in this report** (no complete folder made by this "
            f"code yet; `make robustness` resumes them): {', '.join(gone)}.\n\n",
            1,
        )
    (out / "robustness.md").write_text(md)
    _figure(cells, sweeps, out)
    return len(cells)
