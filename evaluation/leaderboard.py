"""``auvctl leaderboard BASE RUN...``: a user's compare runs ranked with the committed
methods, on the same episodes.

A submission is a compare folder (``episodes.csv`` and ``run.json``; docs/evaluation.md,
"Leaderboard"). It joins only where it ran the very episodes of ``BASE``: the same base
seed and runs, the same scenarios to the last parameter (condition included) and the same
code fingerprint (the same sources an episode runs through, so the same plant, worlds and
controllers: :mod:`.fingerprint`); otherwise it is
refused with one line naming what differs. Rows are verified as ``auvctl report``
verifies them, against its run.json.  ``row_sha256`` is a checksum anyone can recompute,
not a seal, so each submitted method is verified by replay: a random sample of its
episodes (5 %, at least 10) is re-simulated here and must agree (outcome exactly, metrics
to 1e-6 relative), or the submission is refused; a method that cannot be built here as it
was run is ranked "unverified".  Methods are ranked by Avoid % pooled over the scenarios
(Wilson 95 %), then by mission time; each submitted method is tested against every base
method on the paired episodes (exact McNemar).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError
from auvctl.evaluation import paper
from auvctl.evaluation.episodes import read_run_json
from auvctl.safeio import refuse_links

#: replayed share of a submission's episodes per method (at least REPLAY_MIN of them)
REPLAY_SHARE, REPLAY_MIN = 0.05, 10
REPLAY_RTOL = 1e-6  # relative: metrics of two simulator builds differ in the last digits
#: what two compare folders must share to be ranked together (run.json keys); a run of
#: fewer runs per scenario is ranked on the same prefix of the base (runs 0..N-1 are the
#: same episodes)
MUST_MATCH = ("base_seed", "scenarios", "code_fingerprint", "condition")
COLUMNS = ("rank", "method", "source", "episodes", "avoid_pct", "avoid_lo", "avoid_hi",
           "time_s_mean", "rud_tv_deg_mean", "min_dis_m_mean", "verified")  # fmt: skip
ALPHA = 0.05


def _meta(folder: Path) -> dict[str, Any]:
    path = folder / "run.json"
    if not path.exists():
        raise UserError(f"{folder} is not a compare folder (no run.json); see docs/evaluation.md")
    return read_run_json(path)


def replay_check(run: Path, rows: list[dict[str, Any]], rng: random.Random) -> dict[str, str]:
    """Method -> how its rows were verified: a random sample (REPLAY_SHARE, at least
    REPLAY_MIN) re-simulated here and compared ("replayed K of N"), or "unverified: WHY"
    where the method cannot be built here as it was run.  A mismatch is a UserError."""
    from auvctl.evaluation.fingerprint import code_fingerprint

    meta = _meta(run)
    by_method: dict[str, list[dict[str, Any]]] = {}
    for r in rows:
        by_method.setdefault(r["method"], []).append(r)
    here = code_fingerprint()
    if meta.get("code_fingerprint") != here:
        made = meta.get("code_fingerprint")
        why = f"unverified: made by other episode code ({made}, here {here})"
        return dict.fromkeys(by_method, why)
    return {m: _replay_method(run, m, mrows, meta, rng) for m, mrows in by_method.items()}


def _buildable(m: str, meta: dict[str, Any]) -> tuple[Any, str | None] | str:
    """(spec, weights SHA-256) of method ``m`` as run, or why it cannot be built here."""
    from auvctl.evaluation.registry import MethodUnavailable, resolve

    try:
        spec = resolve(m, (meta.get("method_options") or {}).get(m))
        ctrl = spec.make()
    except (ValueError, TypeError, MethodUnavailable) as exc:
        return f"cannot be built here ({str(exc)[:80]})"
    weights = getattr(ctrl, "weights_sha256", None)
    ctrl.close()
    return spec, weights


def _replay_method(run: Path, m: str, rows: list[dict[str, Any]], meta: dict[str, Any],
                   rng: random.Random) -> str:  # fmt: skip
    from auvctl.evaluation.compare import _hash, episode_config
    from auvctl.evaluation.runner import EpisodeTask, run_episode
    from auvctl.evaluation.show import _scenario

    built = _buildable(m, meta)
    if isinstance(built, str):
        return f"unverified: {built}"
    spec, weights = built
    scen = {}
    for name in sorted({r["scenario"] for r in rows}):
        sc = _scenario(meta, name)
        if json.loads(json.dumps(sc.as_dict(), default=str)) != meta["scenarios"].get(name):
            return f"unverified: scenario {name} cannot be rebuilt here"
        scen[name] = sc
    want = {n: _hash(episode_config(spec, sc, int(meta["base_seed"]), weights))
            for n, sc in scen.items()}  # fmt: skip
    if any(r["config_hash"] != want[r["scenario"]] for r in rows):
        return f"unverified: run with other options or weights than {m} here"
    k = min(len(rows), max(REPLAY_MIN, math.ceil(REPLAY_SHARE * len(rows))))
    for r in rng.sample(rows, k):
        task = EpisodeTask(spec, scen[r["scenario"]], int(r["run"]), int(r["seed"]))
        bad = _differs(run_episode(task).row, r)
        if bad:
            raise UserError(
                f"{run}: {m} {r['scenario']} run {r['run']} does not replay: {bad}; the "
                "submission is refused (its rows are not what its method does)"
            )
    return f"replayed {k} of {len(rows)}"


def _differs(got: dict[str, Any], row: dict[str, Any]) -> str | None:
    """What differs between a replayed row and a submitted one (None: they agree, floats
    to REPLAY_RTOL)."""
    from auvctl.evaluation.metrics import METRIC_COLUMNS

    if got["outcome"] != row["outcome"]:
        return f"outcome {row['outcome']} in the row, {got['outcome']} replayed"
    for c in METRIC_COLUMNS:
        a, b = float(got[c]), float(row[c])
        if not (
            a == b or (math.isnan(a) and math.isnan(b)) or math.isclose(a, b, rel_tol=REPLAY_RTOL)
        ):
            return f"{c} {b!r} in the row, {a!r} replayed"
    return None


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


def leaderboard(
    base: Path, runs: list[Path], rng: random.Random | None = None
) -> tuple[list[dict], list[dict]]:
    """(ranked rows, paired tests of every submitted method against every base method),
    on runs 0..N-1 of every scenario, N the fewest runs of any submission; each submission
    is verified by replay first (:func:`replay_check`)."""
    # here, not at the top: `auvctl leaderboard --help` imports neither (scipy)
    from auvctl.evaluation.report import load_episodes
    from auvctl.evaluation.stats import mcnemar_exact

    rng = rng or random.SystemRandom()
    verified: dict[str, str] = {}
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
    ranked: dict[Path, list[dict[str, Any]]] = {}
    for run in runs:  # every load and name check first: the replay is the slow part
        ranked[run] = [r for r in load_episodes(run) if r["run"] < n]
        for r in ranked[run]:
            m = r["method"]
            if m in by_method and by_method[m][0] != str(run):
                raise UserError(
                    f"{run}: method {m!r} is already on the board (from {by_method[m][0]}); "
                    "give yours another name"
                )
            if m not in by_method:
                mine.append(m)
            by_method.setdefault(m, (str(run), []))[1].append(r)
    for run, rows in ranked.items():  # the rows that are ranked are the rows replayed
        verified.update(replay_check(run, rows, rng))
    table = [_row(m, src, rows) for m, (src, rows) in by_method.items()]
    for t in table:
        t["verified"] = verified.get(t["method"], "base")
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
    refuse_links(out)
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
          "| rank | method | from | episodes | Avoid % | time s | rudder deg | clearance m "
          "| verified |",
          "|---|---|---|---|---|---|---|---|---|"]  # fmt: skip
    for t in table:
        md.append(
            f"| {t['rank']} | {paper.LABELS.get(t['method'], t['method'])} | `{t['source']}` | "
            f"{t['episodes']} | {t['avoid_pct']:.1f} [{t['avoid_lo']:.1f}, {t['avoid_hi']:.1f}] "
            f"| {_num(t['time_s_mean'], 1)} | {_num(t['rud_tv_deg_mean'], 0)} | "
            f"{_num(t['min_dis_m_mean'], 2)} | {t['verified']} |"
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
