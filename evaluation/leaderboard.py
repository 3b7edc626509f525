"""``auvctl leaderboard BASE RUN...``: a user's compare runs ranked with the committed
methods, on the same episodes.

A submission is a compare folder (``episodes.csv`` and ``run.json``; docs/evaluation.md,
"Leaderboard"). It joins only where it ran the very episodes of ``BASE``: the same base
seed and runs, the same scenarios to the last parameter (condition included) and the same
code fingerprint (the same sources an episode runs through, so the same plant, worlds and
controllers: :mod:`.fingerprint`); otherwise it is
refused with one line naming what differs. Rows are verified as ``auvctl report``
verifies them. Methods are ranked by Avoid % pooled over the scenarios (Wilson 95 %), then
by mission time; each submitted method is tested against every base method on the
paired episodes (exact McNemar).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError
from auvctl.evaluation import paper

#: what two compare folders must share to be ranked together (run.json keys); a run of
#: fewer runs per scenario is ranked on the same prefix of the base (runs 0..N-1 are the
#: same episodes)
MUST_MATCH = ("base_seed", "scenarios", "code_fingerprint", "condition")
COLUMNS = ("rank", "method", "source", "episodes", "avoid_pct", "avoid_lo", "avoid_hi",
           "time_s_mean", "rud_tv_deg_mean", "min_dis_m_mean")  # fmt: skip
ALPHA = 0.05


def _meta(folder: Path) -> dict[str, Any]:
    path = folder / "run.json"
    if not path.exists():
        raise UserError(f"{folder} is not a compare folder (no run.json); see docs/evaluation.md")
    try:
        return json.loads(path.read_text())
    except ValueError:
        raise UserError(f"{path} is not a run description written by compare") from None


def check_same_episodes(base: Path, run: Path) -> int:
    """``run``'s runs per scenario; UserError unless ``run`` played ``base``'s episodes
    (all of them, or runs 0..N-1 of each scenario: the same prefix)."""
    a, b = _meta(base), _meta(run)
    n, n_base = b.get("runs"), a.get("runs")
    if not (isinstance(n, int) and isinstance(n_base, int) and 1 <= n <= n_base):
        raise UserError(
            f"{run} did not run the episodes of {base}: its runs differ ({n} against "
            f"{n_base}: at most the base's); rerun it with "
            f"`auvctl compare --seed {a.get('base_seed')} --runs {n_base}` on the same auvctl"
        )
    for key in MUST_MATCH:
        if a.get(key) != b.get(key):
            raise UserError(
                f"{run} did not run the episodes of {base}: its {key} differs "
                f"({_short(b.get(key))} against {_short(a.get(key))}); rerun it with "
                f"`auvctl compare --seed {a.get('base_seed')} --runs {a.get('runs')}` "
                "on the same auvctl"
            )
    return n


def prefix_runs(base: Path, runs: list[Path]) -> int:
    """The runs per scenario ranked: the fewest of any of ``runs`` (each checked)."""
    return min(check_same_episodes(base, run) for run in runs)


def _short(v: Any) -> str:
    text = json.dumps(v, sort_keys=True) if isinstance(v, dict | list) else str(v)
    return text if len(text) <= 40 else text[:37] + "..."


def _row(method: str, source: str, rows: list[dict[str, Any]]) -> dict[str, Any]:
    from auvctl.evaluation.stats import wilson_interval

    succ = [r for r in rows if r["success"]]
    lo, hi = wilson_interval(len(succ), len(rows))

    def mean(key: str) -> float:
        v = [r[key] for r in succ if math.isfinite(r[key])]
        return float(np.mean(v)) if v else math.nan

    return {
        "method": method, "source": source, "episodes": len(rows),
        "avoid_pct": 100.0 * len(succ) / len(rows), "avoid_lo": 100.0 * lo,
        "avoid_hi": 100.0 * hi, "time_s_mean": mean("time_s"),
        "rud_tv_deg_mean": mean("rud_tv_deg"), "min_dis_m_mean": mean("min_dis_m"),
    }  # fmt: skip


def leaderboard(base: Path, runs: list[Path]) -> tuple[list[dict], list[dict]]:
    """(ranked rows, paired tests of every submitted method against every base method),
    on runs 0..N-1 of every scenario, N the fewest runs of any submission."""
    # here, not at the top: `auvctl leaderboard --help` imports neither (scipy)
    from auvctl.evaluation.report import load_episodes
    from auvctl.evaluation.stats import mcnemar_exact

    seen = {base.resolve()}
    for run in runs:
        if run.resolve() in seen:
            raise UserError(f"{run} is given twice (or is the base folder); give each run once")
        seen.add(run.resolve())
    n = prefix_runs(base, runs)
    by_method: dict[str, tuple[str, list[dict[str, Any]]]] = {}
    for r in load_episodes(base):
        if r["run"] < n:
            by_method.setdefault(r["method"], (str(base), []))[1].append(r)
    mine: list[str] = []
    for run in runs:
        for r in (r for r in load_episodes(run) if r["run"] < n):
            m = r["method"]
            if m in by_method and by_method[m][0] != str(run):
                raise UserError(
                    f"{run}: method {m!r} is already on the board (from {by_method[m][0]}); "
                    "give yours another name"
                )
            if m not in by_method:
                mine.append(m)
            by_method.setdefault(m, (str(run), []))[1].append(r)
    table = [_row(m, src, rows) for m, (src, rows) in by_method.items()]
    table.sort(key=lambda t: (-t["avoid_pct"], t["time_s_mean"] if math.isfinite(
        t["time_s_mean"]) else math.inf))  # fmt: skip
    for i, t in enumerate(table, 1):
        t["rank"] = i
    succ = {m: {(r["scenario"], r["run"]): bool(r["success"]) for r in rows}
            for m, (_, rows) in by_method.items()}  # fmt: skip
    base_methods = [m for m in by_method if m not in mine]
    tests = []
    for m in mine:
        for ref in base_methods:
            keys = sorted(set(succ[m]) & set(succ[ref]))
            a = np.array([succ[m][k] for k in keys])
            b = np.array([succ[ref][k] for k in keys])
            diff = 100.0 * (a.mean() - b.mean())
            tests.append(
                {"method": m, "against": ref, "n": len(keys), "diff_pct": diff,
                 "p": mcnemar_exact(a, b)}
            )  # fmt: skip
    return table, tests


def write(
    out: Path, table: list[dict], tests: list[dict], base: Path, n_runs: int | None = None
) -> None:
    """leaderboard.csv and leaderboard.md in ``out`` (``n_runs``: the runs per scenario
    ranked, when fewer than the base's)."""
    out.mkdir(parents=True, exist_ok=True)
    with (out / "leaderboard.csv").open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for t in table:
            w.writerow([f"{t[c]:.4g}" if isinstance(t[c], float) else t[c] for c in COLUMNS])
    meta = _meta(base)
    n = meta.get("runs") if n_runs is None else n_runs
    runs = f"{n} runs per scenario" + ("" if n == meta.get("runs") else f" (runs 0..{n - 1})")
    md = ["# Leaderboard", "",
          f"On the episodes of `{base}`: base seed {meta.get('base_seed')}, "
          f"{runs}, condition {meta.get('condition', 'nominal')}. "
          "Avoid % pooled over the scenarios [Wilson 95 %]; time, rudder and clearance are "
          "means over successful runs.", "",
          "| rank | method | from | episodes | Avoid % | time s | rudder deg | clearance m |",
          "|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in table:
        md.append(
            f"| {t['rank']} | {paper.LABELS.get(t['method'], t['method'])} | `{t['source']}` | "
            f"{t['episodes']} | {t['avoid_pct']:.1f} [{t['avoid_lo']:.1f}, {t['avoid_hi']:.1f}] "
            f"| {_num(t['time_s_mean'], 1)} | {_num(t['rud_tv_deg_mean'], 0)} | "
            f"{_num(t['min_dis_m_mean'], 2)} |"
        )
    if tests:
        md += ["", "Submitted methods against every base method on the paired episodes "
               f"(exact McNemar; `*` p < {ALPHA}):", "",
               "| method | against | pairs | success difference (points) | p |",
               "|---|---|---|---|---|"]  # fmt: skip
        for s in tests:
            star = "*" if s["p"] < ALPHA else ""
            md.append(f"| {s['method']} | {paper.LABELS.get(s['against'], s['against'])} | "
                      f"{s['n']} | {s['diff_pct']:+.1f}{star} | {s['p']:.3g} |")  # fmt: skip
    (out / "leaderboard.md").write_text("\n".join(md) + "\n")


def _num(v: float, digits: int) -> str:
    return "-" if not math.isfinite(v) else f"{v:.{digits}f}"


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("base", help="the compare folder to rank against (e.g. results)")
    sp.add_argument("runs", nargs="+", help="your compare folders (same seed, runs, auvctl)")
    sp.add_argument("--out", default="runs/leaderboard", help="where the tables go")
    return run


def run(args: argparse.Namespace) -> int:
    base, runs = Path(args.base), [Path(r) for r in args.runs]
    table, tests = leaderboard(base, runs)
    write(Path(args.out), table, tests, base, prefix_runs(base, runs))
    top = table[0]
    print(f"leaderboard: {len(table)} methods, first {top['method']} "
          f"({top['avoid_pct']:.1f} %); {args.out}/leaderboard.md")  # fmt: skip
    return 0
