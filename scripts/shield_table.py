"""Markdown rows of docs/training.md's safety-layer tables, from `auvctl compare` folders.

    python scripts/shield_table.py runs/shield/dev-777 runs/shield/dev-778

pools the folders' episodes per method (the folders must hold other base seeds and the
same method options) and prints one row per method: Avoid % per scenario, mean total rudder
variation (deg) and mission time (s) over successful runs, collisions / other failures,
and the share of steps the safety layer's fallback flew. It refuses compare's and the
held-out base seeds (auvctl.evaluation.seed_ranges.TABLE_SEEDS): the layer is tuned on
development seeds only.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

from auvctl.evaluation.seed_ranges import TABLE_SEEDS

SCENARIOS = ("static", "low-speed", "high-speed")
RESERVED = TABLE_SEEDS


def _meta(folder: Path) -> dict:
    meta = json.loads((folder / "run.json").read_text())
    if int(meta["base_seed"]) in RESERVED:
        sys.exit(f"{folder}: base seed {meta['base_seed']} is an evaluation seed; use dev seeds")
    return meta


def _rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "episodes.csv", newline="") as fh:
        return list(csv.DictReader(fh))


def _mean(xs: list[float]) -> float:
    return sum(xs) / len(xs) if xs else float("nan")


def table(folders: list[Path]) -> list[str]:
    """The header and one markdown row per method, in the folders' order."""
    metas = [_meta(f) for f in folders]
    seeds = [m["base_seed"] for m in metas]
    if len(set(seeds)) != len(seeds):
        sys.exit(f"base seeds {seeds}: pool folders of different base seeds (other episodes)")
    if any(m.get("method_options") != metas[0].get("method_options") for m in metas):
        sys.exit("the folders ran the methods with different --method-option settings")
    by: dict[str, list[dict[str, str]]] = defaultdict(list)
    for f in folders:
        for r in _rows(f):
            by[r["method"]].append(r)
    out = [
        "| method | Avoid % (static / low / high) | Rud deg | Time s | collisions / other "
        "| fallback % of steps |",
        "|---|---|---|---|---|---|",
    ]
    for m, rows in by.items():
        av, rud, tm = [], [], []
        for s in SCENARIOS:
            sc = [r for r in rows if r["scenario"] == s]
            ok = [r for r in sc if r["success"] == "1"]
            av.append(f"{100 * len(ok) / max(len(sc), 1):.1f}")
            rud.append(f"{_mean([float(r['rud_tv_deg']) for r in ok]):.0f}")
            tm.append(f"{_mean([float(r['time_s']) for r in ok]):.1f}")
        coll = sum(r["outcome"] == "collision" for r in rows)
        other = sum(r["success"] != "1" for r in rows) - coll
        stats = [json.loads(r["controller_stats"] or "{}") for r in rows]
        share = [s["shield_share"] for s in stats if "shield_share" in s]
        cell = f"{100 * _mean(share):.1f}" if share else ""
        out.append(f"| {m} | {' / '.join(av)} | {' / '.join(rud)} | {' / '.join(tm)} | "
                   f"{coll} / {other} | {cell} |")  # fmt: skip
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("folders", nargs="+", type=Path)
    print("\n".join(table(ap.parse_args().folders)))


if __name__ == "__main__":
    main()
