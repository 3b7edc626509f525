"""Tables, figures and ``report.md`` from ``episodes.csv`` (``auvctl report DIR``).

Everything here is recomputed from the files ``auvctl compare`` wrote, so a comparison
can be re-reported without rerunning it, and the committed results can be checked.
Aggregation rules (also in docs/evaluation.md): Avoid is the share of episodes that reach
the goal in time without collision, with a Wilson 95 % interval; Time, MinDis, Rud and
the other continuous metrics are averaged over successful episodes (mean +- std and a
seeded bootstrap 95 % interval); MinDis shows '-' in the LaTeX tables where the method
collided at least once, as the paper does.
"""

from __future__ import annotations

import csv
import json
import math
import sys
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError
from auvctl.evaluation import paper
from auvctl.evaluation.episodes import (
    EPISODE_COLUMNS,
    check_against_run,
    read_rows,
    read_run_json,
)
from auvctl.evaluation.heldout import heldout_folders, heldout_markdown
from auvctl.evaluation.reproduction import reproduction_markdown
from auvctl.evaluation.stats import (
    bootstrap_mean_ci,
    mcnemar_exact,
    paired_bootstrap_ci,
    wilcoxon_p,
    wilson_interval,
)
from auvctl.figures import save_figure
from auvctl.safeio import refuse_links

CONT = ("time_s", "min_dis_m", "rud_tv_deg", "stern_tv_deg", "path_m", "energy_j", "peak_cti")
SUMMARY_COLUMNS = (
    "method",
    "scenario",
    "n",
    "successes",
    "avoid_pct",
    "avoid_lo",
    "avoid_hi",
    "collisions",
    "timeouts",
    "other_failures",
    *[f"{m}_{s}" for m in CONT for s in ("mean", "std", "lo", "hi")],
    "min_dis_all_min",
)
PAIRED_COLUMNS = (
    "scenario",
    "method",
    "reference",
    "n_paired",
    "success_diff_pct",
    "mcnemar_p",
    "n_both_success",
    "time_diff",
    "time_diff_lo",
    "time_diff_hi",
    "time_wilcoxon_p",
    "rud_diff",
    "rud_diff_lo",
    "rud_diff_hi",
    "rud_wilcoxon_p",
    "min_dis_diff",
    "min_dis_wilcoxon_p",
)
# fixed radar normalisation (outer = better); documented in docs/evaluation.md
RADAR_AXES = (
    ("Avoid", "avoid_pct", lambda v: v / 100.0, "{:.0f} %"),
    ("Time", "time_s_mean", lambda v: 1.0 - (v - 50.0) / 100.0, "{:.1f} s"),
    ("MinDis", "min_dis_m_mean", lambda v: v / 1.0, "{:.2f} m"),
    ("Rud", "rud_tv_deg_mean", lambda v: 1.0 - v / 1200.0, "{:.0f} deg"),
    ("Energy", "energy_j_mean", lambda v: 1.0 - (v - 200.0) / 800.0, "{:.0f} J"),
)


def _f(x: Any) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return math.nan


def load_episodes(folder: Path) -> list[dict[str, Any]]:
    """The verified rows of ``folder/episodes.csv`` with numeric columns as numbers; rows
    that fail verification are dropped with one line each on stderr."""
    path = Path(folder) / "episodes.csv"
    if not path.exists():
        raise UserError(f"{path} does not exist; run `auvctl compare --out {folder}` first")
    runs, meta = None, None
    meta_path = Path(folder) / "run.json"
    if meta_path.exists():
        meta = read_run_json(meta_path)
        try:
            runs = int(meta.get("runs")) or None
        except (ValueError, TypeError):
            raise UserError(f"{meta_path} is not a run description written by compare") from None
    rows = load_episode_file(path, runs)
    if meta is not None:
        check_against_run(rows, meta, str(path))
    return rows


def load_episode_file(path: Path, runs: int | None = None) -> list[dict[str, Any]]:
    """The verified rows of an episodes.csv file with numeric columns as numbers."""
    rows: list[dict[str, Any]] = list(
        read_rows(Path(path), EPISODE_COLUMNS, runs, warn=lambda m: print(m, file=sys.stderr))
    )
    for r in rows:
        r["run"] = int(r["run"])
        r["success"] = int(r["success"])
        for m in (*CONT, "rud_max_step_deg", "steps"):
            r[m] = _f(r.get(m))
    return rows


#: where a comparison keeps its across-seed run (``auvctl compare --methods seeds``)
SEEDS_FOLDER = "seeds"


def seed_episodes(folder: Path, meta: dict[str, Any]) -> list[dict[str, Any]] | None:
    """The rows of ``folder/seeds`` when it ran the same episodes as ``folder`` (same base
    seed, runs and condition); else None, with one line saying why."""
    sub = Path(folder) / SEEDS_FOLDER
    if not (sub / "episodes.csv").exists():
        return None
    try:
        smeta = json.loads((sub / "run.json").read_text())
    except (OSError, ValueError):
        print(f"report: {sub} has no readable run.json; across-seed claims left out",
              file=sys.stderr)  # fmt: skip
        return None
    keys = ("base_seed", "runs", "condition")
    if any(smeta.get(k) != meta.get(k) for k in keys):
        print(f"report: {sub} ran other episodes than {folder} ("
              + ", ".join(f"{k} {smeta.get(k)} vs {meta.get(k)}" for k in keys)
              + "); across-seed claims left out", file=sys.stderr)  # fmt: skip
        return None
    rows = load_episodes(sub)
    main = {r["scenario"] for r in load_episodes(folder)}
    if {r["scenario"] for r in rows} != main:
        print(f"report: {sub} ran other scenarios than {folder}; across-seed claims left out",
              file=sys.stderr)  # fmt: skip
        return None
    return rows


def _seed(*parts: str) -> int:
    return zlib.crc32("|".join(parts).encode())


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One summary row per (method, scenario), in the order the episodes are listed."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["method"], r["scenario"]), []).append(r)
    out = []
    for (method, scen), g in groups.items():
        n = len(g)
        succ = [r for r in g if r["success"]]
        k = len(succ)
        lo, hi = wilson_interval(k, n)
        row: dict[str, Any] = {
            "method": method,
            "scenario": scen,
            "n": n,
            "successes": k,
            "avoid_pct": 100.0 * k / n,
            "avoid_lo": 100.0 * lo,
            "avoid_hi": 100.0 * hi,
            "collisions": sum(r["outcome"] == "collision" for r in g),
            "timeouts": sum(r["outcome"] == "timeout" for r in g),
        }
        row["other_failures"] = n - k - row["collisions"] - row["timeouts"]
        for m in CONT:
            x = np.array([r[m] for r in succ], dtype=float)
            x = x[np.isfinite(x)]
            if x.size:
                ci = bootstrap_mean_ci(x, seed=_seed(method, scen, m))
                row.update(
                    {
                        f"{m}_mean": float(x.mean()),
                        f"{m}_std": float(x.std(ddof=1)) if x.size > 1 else 0.0,
                        f"{m}_lo": ci[0],
                        f"{m}_hi": ci[1],
                    }
                )
            else:
                row.update({f"{m}_{s}": math.nan for s in ("mean", "std", "lo", "hi")})
        row["min_dis_all_min"] = float(np.nanmin([r["min_dis_m"] for r in g]))
        out.append(row)
    return out


def paired_tests(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each method against the reference (``hdao`` if run, else the first method listed),
    on the same episodes (same scenario and run index)."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    if len(methods) < 2:
        return []
    ref = "hdao" if "hdao" in methods else methods[0]
    by = {(r["method"], r["scenario"], r["run"]): r for r in rows}
    out = []
    for scen in dict.fromkeys(r["scenario"] for r in rows):
        for m in methods:
            if m == ref:
                continue
            runs = sorted(
                {r["run"] for r in rows if r["scenario"] == scen and r["method"] == m}
                & {r["run"] for r in rows if r["scenario"] == scen and r["method"] == ref}
            )
            if not runs:
                continue
            a = [by[(m, scen, i)] for i in runs]
            b = [by[(ref, scen, i)] for i in runs]
            sa = np.array([r["success"] for r in a], bool)
            sb = np.array([r["success"] for r in b], bool)
            both = sa & sb

            def diff(metric: str, a=a, b=b, both=both, scen=scen, m=m):  # type: ignore[no-untyped-def]
                xa = np.array([r[metric] for r in a], float)[both]
                xb = np.array([r[metric] for r in b], float)[both]
                mean, lo, hi = paired_bootstrap_ci(xa, xb, seed=_seed(scen, m, metric))
                return mean, lo, hi, wilcoxon_p(xa, xb)

            t = diff("time_s")
            rd = diff("rud_tv_deg")
            md = diff("min_dis_m")
            out.append(
                {
                    "scenario": scen,
                    "method": m,
                    "reference": ref,
                    "n_paired": len(runs),
                    "success_diff_pct": 100.0 * (sa.mean() - sb.mean()),
                    "mcnemar_p": mcnemar_exact(sa, sb),
                    "n_both_success": int(both.sum()),
                    "time_diff": t[0],
                    "time_diff_lo": t[1],
                    "time_diff_hi": t[2],
                    "time_wilcoxon_p": t[3],
                    "rud_diff": rd[0],
                    "rud_diff_lo": rd[1],
                    "rud_diff_hi": rd[2],
                    "rud_wilcoxon_p": rd[3],
                    "min_dis_diff": md[0],
                    "min_dis_wilcoxon_p": md[3],
                }
            )
    return out


def _write_csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow(
                [
                    "nan"
                    if isinstance(r[c], float) and math.isnan(r[c])
                    else (repr(float(r[c])) if isinstance(r[c], float) else r[c])
                    for c in columns
                ]
            )


def _pm(mean: float, std: float, digits: int) -> str:
    if math.isnan(mean):
        return "--"
    return f"{mean:.{digits}f} $\\pm$ {std:.{digits}f}"


def latex_table(summary: list[dict[str, Any]], methods: list[str], caption: str, label: str) -> str:
    """A booktabs table laid out like the paper's (methods not run are omitted)."""
    by = {(r["method"], r["scenario"]): r for r in summary}
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    shown = [m for m in methods if any((m, s) in by for s in scen)]
    missing = [paper.LABELS.get(m, m) for m in methods if m not in shown]
    cap = caption + (f"; not run here: {', '.join(missing)}" if missing else "")
    lines = [
        "\\begin{table}[t]",
        "\\centering",
        f"\\caption{{{cap}. Avoid: share of {summary[0]['n'] if summary else 0} runs reaching "
        "the goal without collision, Wilson 95\\,\\% interval in brackets; Time, MinDis, Rud: "
        "mean $\\pm$ std over successful runs; MinDis is -- where the method collided.}",
        f"\\label{{{label}}}",
        "\\begin{tabular}{llrrrr}",
        "\\toprule",
        "Scenario & Method & Avoid (\\%) & Time (s) & MinDis (m) & Rud ($^\\circ$) \\\\",
        "\\midrule",
    ]
    for s in scen:
        rows = [by[(m, s)] for m in shown if (m, s) in by]
        for j, r in enumerate(rows):
            sl = paper.SCENARIO_LABELS.get(s, s) if j == 0 else ""
            md = "--" if r["collisions"] else _pm(r["min_dis_m_mean"], r["min_dis_m_std"], 2)
            lines.append(
                f"{sl} & {paper.LABELS.get(r['method'], r['method'])} & "
                f"{r['avoid_pct']:.0f} "
                f"{{\\scriptsize[{r['avoid_lo']:.0f}, {r['avoid_hi']:.0f}]}} & "
                f"{_pm(r['time_s_mean'], r['time_s_std'], 1)} & {md} & "
                f"{_pm(r['rud_tv_deg_mean'], r['rud_tv_deg_std'], 1)} \\\\"
            )
        if rows and s != scen[-1]:
            lines.append("\\midrule")
    lines += ["\\bottomrule", "\\end{tabular}", "\\end{table}", ""]
    return "\n".join(lines)


def method_colours(methods: list[str]) -> dict[str, Any]:
    """One distinct colour per method: tab10, or tab20 beyond ten methods."""
    import matplotlib.pyplot as plt

    cmap, n = (plt.cm.tab10, 10) if len(methods) <= 10 else (plt.cm.tab20, 20)
    return {m: cmap(i % n) for i, m in enumerate(methods)}


def _radar(summary: list[dict[str, Any]], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    methods = list(dict.fromkeys(r["method"] for r in summary))
    by = {(r["method"], r["scenario"]): r for r in summary}
    colours = method_colours(methods)
    k = len(RADAR_AXES)
    ang = np.linspace(0, 2 * np.pi, k, endpoint=False)
    fig = plt.figure(figsize=(5.2 * len(scen), 6.2))
    for j, s in enumerate(scen):
        ax = fig.add_subplot(1, len(scen), j + 1, projection="polar")
        raw_lines = []
        for m in methods:
            r = by.get((m, s))
            if r is None:
                continue
            vals = [
                float(np.clip(f(r[key]), 0, 1)) if not math.isnan(r[key]) else 0.0
                for _, key, f, _ in RADAR_AXES
            ]
            c = colours[m]
            ax.plot(np.r_[ang, ang[0]], np.r_[vals, vals[0]], color=c, label=paper.LABELS.get(m, m))
            ax.fill(np.r_[ang, ang[0]], np.r_[vals, vals[0]], color=c, alpha=0.1)
            raw_lines.append(
                paper.LABELS.get(m, m)
                + ": "
                + ", ".join(
                    fmt.format(r[key]) if not math.isnan(r[key]) else "--"
                    for _, key, _, fmt in RADAR_AXES
                )
            )
        ax.set_xticks(ang)
        ax.set_xticklabels([a[0] for a in RADAR_AXES])
        ax.set_ylim(0, 1)
        ax.set_yticks([0.25, 0.5, 0.75, 1.0])
        ax.set_yticklabels([])
        ax.set_title(paper.SCENARIO_LABELS.get(s, s), pad=14)
        ax.text(
            0.5,
            -0.16,
            "\n".join(raw_lines),
            transform=ax.transAxes,
            ha="center",
            va="top",
            fontsize=7,
        )
    fig.legend(
        *fig.axes[0].get_legend_handles_labels(),
        loc="upper center",
        ncol=max(1, len(methods)),
        frameon=False,
    )
    fig.tight_layout(rect=(0, 0.05, 1, 0.93))
    save_figure(fig, out / "fig4_radar")
    plt.close(fig)


def _trajectories(folder: Path, summary: list[dict[str, Any]]) -> bool:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    methods = list(dict.fromkeys(r["method"] for r in summary))
    tdir = folder / "trajectories"
    if not tdir.exists():
        return False
    colours = method_colours(methods)
    fig, axes = plt.subplots(1, len(scen), figsize=(5.2 * len(scen), 5.4), squeeze=False)
    drawn = False
    for j, s in enumerate(scen):
        ax = axes[0, j]
        obstacles_drawn = False
        for m in methods:
            f = tdir / m / s / "run0000.npz"
            if not f.exists():
                continue
            with np.load(f, allow_pickle=False) as d:
                x, obs, rad = d["x"], d["obstacle_pos"], d["obstacle_radius"]
                start, goal = d["start"], d["goal"]
            ax.plot(x[:, 1], x[:, 0], lw=1.4, color=colours[m], label=paper.LABELS.get(m, m))
            if not obstacles_drawn:
                for q in range(obs.shape[1]):
                    tr = obs[:, q]
                    ax.plot(tr[:, 1], tr[:, 0], color="0.6", lw=0.6, ls=":")
                    for t_i, alpha in ((0, 0.15), (-1, 0.4)):
                        ax.add_patch(
                            Circle((tr[t_i, 1], tr[t_i, 0]), rad[q], color="0.3", alpha=alpha, lw=0)
                        )
                ax.plot(start[1], start[0], "ks", ms=6)
                ax.plot(goal[1], goal[0], "k*", ms=11)
                obstacles_drawn = True
            drawn = True
        ax.set_aspect("equal")
        ax.set_xlabel("East y (m)")
        ax.set_ylabel("North x (m)")
        ax.set_title(f"{paper.SCENARIO_LABELS.get(s, s)} (run 0)")
        ax.legend(fontsize=7, loc="best")
    if drawn:
        fig.tight_layout()
        save_figure(fig, folder / "fig6_trajectories")
    plt.close(fig)
    return drawn


def _num(v: float, digits: int) -> str:
    """A figure as the tables print it: '-' where no run succeeded (NaN)."""
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def _md_cell(r: dict[str, Any] | None) -> str:
    if r is None:
        return "not run"

    md = "-" if r["collisions"] else _num(r["min_dis_m_mean"], 2)
    return (
        f"{r['avoid_pct']:.0f} [{r['avoid_lo']:.0f}, {r['avoid_hi']:.0f}] / "
        f"{_num(r['time_s_mean'], 1)} / {md} / {_num(r['rud_tv_deg_mean'], 1)}"
    )


def _paper_cell(c: paper.Cell | None) -> str:
    if c is None:
        return ""
    md = "-" if c[2] is None else f"{c[2][0]:.2f}"
    return f"{c[0]:g} / {c[1][0]:.1f} / {md} / {c[3][0]:.1f}"


def write_report(folder: Path) -> dict[str, Any]:
    """Regenerate every table and figure in ``folder`` from its episodes.csv."""
    folder = Path(folder)
    refuse_links(folder)
    rows = load_episodes(folder)
    if not rows:
        raise UserError(f"{folder}/episodes.csv has no episodes")
    summary = summarise(rows)
    _write_csv(folder / "summary.csv", SUMMARY_COLUMNS, summary)
    paired = paired_tests(rows)
    _write_csv(folder / "paired.csv", PAIRED_COLUMNS, paired)
    for name, (caption, methods, _) in paper.TABLES.items():
        (folder / f"{name}.tex").write_text(latex_table(summary, methods, caption, f"tab:{name}"))
    all_methods = list(dict.fromkeys(r["method"] for r in summary))
    (folder / "table_all.tex").write_text(
        latex_table(summary, all_methods, "All methods run", "tab:all")
    )
    _radar(summary, folder)
    has_traj = _trajectories(folder, summary)
    meta = {}
    if (folder / "run.json").exists():
        meta = read_run_json(folder / "run.json")
    by = {(r["method"], r["scenario"]): r for r in summary}
    scen = list(dict.fromkeys(r["scenario"] for r in summary))
    md = ["# auvctl comparison report", ""]
    md.append(f"- command: `{meta.get('command', 'unknown')}`")
    md.append(
        f"- auvctl {meta.get('auvctl_version', '?')}, commit `{meta.get('git_commit', '?')}`, "
        f"base seed {meta.get('base_seed', '?')}, condition {meta.get('condition', 'nominal')}"
    )
    md.append(f"- methods run: {', '.join(all_methods)}")
    for m, why in (meta.get("unavailable") or {}).items():
        md.append(f"- unavailable: {m} ({why})")
    md += [
        "",
        "Cells: Avoid % [Wilson 95 % interval] / Time s / MinDis m / Rud deg "
        "(means over successful runs; MinDis '-' where the method collided).",
        "",
    ]
    for caption, methods, table in paper.TABLES.values():
        md += [f"## {caption}", "", "| scenario | method | ours | paper |", "|---|---|---|---|"]
        for s in scen:
            for m in methods:
                md.append(
                    f"| {s} | {paper.LABELS.get(m, m)} | {_md_cell(by.get((m, s)))} | "
                    f"{_paper_cell(table.get(s, {}).get(m))} |"
                )
        md.append("")
    md += [
        "## All methods run",
        "",
        "| scenario | method | n | ours | collisions | timeouts | other | peak CTI | energy J |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        md.append(
            f"| {r['scenario']} | {paper.LABELS.get(r['method'], r['method'])} | {r['n']} | "
            f"{_md_cell(r)} | {r['collisions']} | {r['timeouts']} | {r['other_failures']} | "
            f"{_num(r['peak_cti_mean'], 2)} | {_num(r['energy_j_mean'], 0)} |"
        )
    md.append("")
    if paired:
        md += [
            "## Paired comparisons (same episodes)",
            "",
            f"Reference: {paired[0]['reference']}. McNemar exact test on success; Wilcoxon "
            "signed-rank on episodes both methods completed.",
            "",
            "| scenario | method | success diff (pp) | McNemar p | Rud diff (deg) [95 % CI] "
            "| Wilcoxon p |",
            "|---|---|---|---|---|---|",
        ]
        for p in paired:
            md.append(
                f"| {p['scenario']} | {p['method']} | {p['success_diff_pct']:+.0f} | "
                f"{p['mcnemar_p']:.3g} | {p['rud_diff']:+.1f} [{p['rud_diff_lo']:+.1f}, "
                f"{p['rud_diff_hi']:+.1f}] | {p['rud_wilcoxon_p']:.3g} |"
            )
        md.append("")
    timing = folder / "timing.csv"
    if timing.exists():
        with timing.open() as fh:
            trows = list(csv.DictReader(fh))
        md += [
            "## Compute time (varies run to run; from timing.csv)",
            "",
            "Harness overhead: the episode's wall time beyond the controller's decisions and "
            "the environment's steps, over those two (median over the episodes). Each "
            "worker's first episode of a method also pays one-time warm-up (first calls, "
            "caches), so with a few episodes per worker it reads high.",
            "",
            "| method | episodes | median decision (us) | p99 (us) | harness overhead |",
            "|---|---|---|---|---|",
        ]
        for m in all_methods:
            t = [r for r in trows if r["method"] == m]
            if t:
                med = np.median([_f(r["act_median_us"]) for r in t])
                p99 = np.median([_f(r["act_p99_us"]) for r in t])
                ov = np.median([_f(r["harness_overhead"]) for r in t])
                md.append(f"| {m} | {len(t)} | {med:.1f} | {p99:.1f} | {100 * ov:.1f} % |")
        md.append("")
    md += [
        "## Files",
        "",
        "`episodes.csv` (one row per episode), `summary.csv`, `paired.csv`, "
        "`timing.csv`, `reproduction.md` (the paper's tables beside ours, its claims tested), "
        "`table4.tex`, `table5.tex`, `table6.tex`, `table_all.tex`, "
        "`fig4_radar.png/.pdf`"
        + (", `fig6_trajectories.png/.pdf`" if has_traj else "")
        + ", `trajectories/`. Regenerate with `auvctl report DIR`.",
        "",
    ]
    (folder / "report.md").write_text("\n".join(md))
    repro = reproduction_markdown(summary, rows, meta, seed_episodes(folder, meta))
    held = heldout_folders(folder)
    if held:
        for f in held.values():
            write_report(f)
        repro += "\n" + heldout_markdown(held, load_episodes)
    (folder / "reproduction.md").write_text("# The paper's Tables 4-6 on our model\n\n" + repro)
    return {"summary": summary, "paired": paired, "reproduction": repro}
