"""The power analysis behind the protocol's episode counts (``auvctl confirm --plan PILOT``).

``PILOT`` is one or more compare folders (comma-separated) on a *development* base seed
(:data:`auvctl.evaluation.seed_ranges.DEV_SEEDS`) holding together every policy the protocol runs
(``auvctl compare --seed 777 --methods seeds`` and ``--methods rmpc,apf,hdao+shield``).
From its variances, for every nominal comparison and each candidate count of episodes per
scenario, it projects:

* the primary test's power at the margin, at the protocol's seed count, and the training
  seeds per learned method that 80 % power would take at that count;
* the secondary test's power (the shipped policies, paired per episode): the per-episode
  paired differences' variance pooled over every pair of the two methods' seeds;
* the CPU time of the whole protocol, from the pilot's measured episode times.

The chosen count (:func:`choose`) is the smallest candidate at which every primary
comparison that more episodes can bring to the target power has it, within the CPU budget
(where the budget binds first: the largest count within it); a comparison limited by its
training seeds says how many it would need.  The episode times are those of the committed
paper-protocol runs (:data:`TIMING_FOLDERS`: timing only).  ``evaluation/protocol_power.csv``
records every figure, and ``tests/test_protocol.py`` checks that protocol.toml uses the
chosen count.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats as st

from auvctl.errors import UserError
from auvctl.evaluation.protocol import Protocol

CANDIDATES = (300, 500, 750, 1000, 1500, 2000, 3000)
#: where the episode times come from: the committed paper-protocol runs, made on an idle
#: machine (a pilot's wall times depend on what else the machine was doing)
TIMING_FOLDERS = tuple(Path(__file__).resolve().parents[1] / "results" / d for d in ("", "seeds"))
#: CPU seconds the whole protocol may take (90 minutes on two cores)
CPU_BUDGET_S = 2 * 90 * 60
POWER_FILE = Path(__file__).with_name("protocol_power.csv")


def _secondary_power(rows_a: list[dict[str, Any]], rows_b: list[dict[str, Any]], metric: str,
                     margin: float, kind: str, n_total: int, alpha: float) -> float:  # fmt: skip
    """Power of the paired z-test at the margin with ``n_total`` pairs, from the pilot's
    per-episode differences (every seed of A against every seed of B)."""

    def vec(rows: list[dict[str, Any]]) -> dict[tuple[str, int], dict[str, Any]]:
        return {(r["scenario"], int(r["run"])): r for r in rows}

    var = []
    pa = {}
    for r in rows_a:
        pa.setdefault(r["method"], []).append(r)
    pb = {}
    for r in rows_b:
        pb.setdefault(r["method"], []).append(r)
    for ra in pa.values():
        for rb in pb.values():
            va, vb = vec(ra), vec(rb)
            d = []
            for k, x in va.items():
                y = vb.get(k)
                if y is None:
                    continue
                if metric == "success":
                    d.append(float(bool(x["success"])) - float(bool(y["success"])))
                elif x["success"] and y["success"]:
                    d.append(float(y[metric]) - float(x[metric]))
            if len(d) > 1:
                var.append(float(np.var(d, ddof=1)))
    if not var:
        return math.nan
    sd = math.sqrt(max(float(np.mean(var)), 1e-12))
    se = sd / math.sqrt(n_total)
    return float(st.norm.sf(st.norm.ppf(1 - alpha) - margin / se))


def _cpu(timing: dict[str, float], names: list[str], n: int, heldout: list[str], nh: int,
         conditions: int) -> float:  # fmt: skip
    """CPU seconds of the protocol at n (and nh held-out) episodes per scenario."""
    per = sum(timing.get(m, math.nan) for m in names)
    held = sum(timing.get(m, math.nan) for m in heldout)
    return 3 * (n * per + nh * held * max(conditions - 1, 0))


def _timing(folder: Path) -> dict[str, float]:
    """Mean wall seconds per episode of every policy in the pilot (timing.csv)."""
    tot: dict[str, list[float]] = {}
    with (folder / "timing.csv").open() as fh:
        for r in csv.DictReader(fh):
            tot.setdefault(r["method"], []).append(float(r["episode_wall_s"]))
    return {m: float(np.mean(v)) for m, v in tot.items()}


def plan_rows(p: Protocol, pilot: list[Path], models: Path) -> tuple[list[dict[str, Any]], int]:
    """Every comparison's projected power per candidate count, and the chosen count."""
    from auvctl.evaluation import confirm_stats as cs
    from auvctl.evaluation.confirm import plan_methods
    from auvctl.evaluation.report import load_episodes
    from auvctl.evaluation.seed_ranges import DEV_SEEDS

    rows, runs, timing = [], set(), {}
    for folder in pilot:
        meta = json.loads((folder / "run.json").read_text())
        if int(meta.get("base_seed", -1)) not in DEV_SEEDS or meta.get("purpose") == "confirm":
            raise UserError(f"--plan {folder}: a pilot runs on a development seed "
                            f"({', '.join(map(str, DEV_SEEDS))}), never on a table's")  # fmt: skip
        rows += load_episodes(folder)
        runs.add(int(meta["runs"]))
    for folder in TIMING_FOLDERS:  # episode times only, never outcomes
        timing |= _timing(folder)
    if len(runs) != 1:
        raise UserError("--plan: the pilot folders ran different numbers of runs")
    plan = plan_methods(p, models)
    have = {r["method"] for r in rows}
    missing = sorted({n for v in plan.values() for n in v} - have)
    if missing:
        raise UserError(f"--plan: the pilot lacks {', '.join(missing[:4])}; run them with "
                        "auvctl compare --seed 777 into another folder and name both")  # fmt: skip
    n_pilot = runs.pop()
    # every seed policy, and the shipped policy (timed as its method's first seed)
    names = [n for v in plan.values() for n in v] + [plan[m][0] for m in p.seeded]
    held = [n for m in p.heldout_methods for n in plan[m]]
    out = []
    for n in CANDIDATES:
        cpu = _cpu(timing, names, n, held, p.heldout_episodes, len(p.conditions))
        ok = cpu <= CPU_BUDGET_S
        for h in p.hypotheses:
            if h.conditions != ("nominal",) or h.kind == "at-least":
                continue
            margin = p.margins[h.metric]
            a = cs.scores(rows, plan[h.a], h.scenarios, h.metric, h.a in p.seeded)
            for b_name in h.b:
                b = cs.scores(rows, plan[b_name], h.scenarios, h.metric, b_name in p.seeded)
                se, df = cs._scaled(a, b, p.min_seeds, n / n_pilot)
                r = cs.compare(a, b, None, h.kind, h.metric, margin, p.alpha)
                need = cs.what_decides(a, b, margin, margin, p.alpha, p.power_target,
                                       n / n_pilot, as_here=False)  # fmt: skip
                ra = [x for x in rows if x["method"] in plan[h.a] and x["scenario"] in h.scenarios]
                rb = [
                    x for x in rows if x["method"] in plan[b_name] and x["scenario"] in h.scenarios
                ]
                sec = _secondary_power(ra, rb, h.metric, margin, h.kind, n * len(h.scenarios),
                                       p.alpha)  # fmt: skip
                out.append({
                    "episodes": n, "hypothesis": h.id, "a": h.a, "b": b_name,
                    "metric": h.metric, "pilot_delta": round(r["delta"], 5),
                    "primary_power": round(cs.power_at(margin, se, df, p.alpha), 3),
                    "primary_needs": need, "secondary_power": round(sec, 3),
                    "protocol_cpu_s": round(cpu), "within_budget": ok,
                })  # fmt: skip
    return out, choose(out, p.power_target)


def choose(out: list[dict[str, Any]], target: float) -> int:
    """The smallest count at which every primary comparison has ``target`` power at its
    margin or cannot reach it with more episodes (its seeds limit it), within the budget;
    where the budget binds first, the largest count within it."""
    top = max(CANDIDATES)
    reachable = {(x["hypothesis"], x["b"]) for x in out
                 if x["episodes"] == top and x["primary_power"] >= target}  # fmt: skip
    within = [n for n in CANDIDATES if all(x["within_budget"] for x in out if x["episodes"] == n)]
    for n in within:
        if all(x["primary_power"] >= target for x in out
               if x["episodes"] == n and (x["hypothesis"], x["b"]) in reachable):  # fmt: skip
            return n
    return max(within or [CANDIDATES[0]])


def write_plan(p: Protocol, pilot: list[Path], models: Path, path: Path = POWER_FILE) -> None:
    """protocol_power.csv: every projection, and the chosen count in its last line."""
    rows, chosen = plan_rows(p, pilot, models)
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        names = ", ".join(f.name for f in pilot)
        fh.write(f"# chosen: {chosen} episodes per scenario (pilot {names})\n")
    print(f"confirm --plan: {chosen} episodes per scenario; every projection in {path}")
