"""The held-out evaluation's summary: every method under every condition of
:mod:`auvctl.evaluation.conditions`, from the compare folders under ``DIR/heldout/``.

``make heldout`` writes ``results/heldout/CONDITION/`` (one ``auvctl compare`` each);
``auvctl report results`` regenerates their reports and this table, which goes into
``results/reproduction.md`` and the README.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from auvctl.evaluation import paper
from auvctl.evaluation.conditions import CONDITIONS
from auvctl.evaluation.stats import wilson_interval


def heldout_folders(folder: Path) -> dict[str, Path]:
    """Condition name -> its compare folder under ``folder/heldout`` (known order)."""
    root = Path(folder) / "heldout"
    return {c: root / c for c in CONDITIONS if (root / c / "episodes.csv").exists()}


def heldout_markdown(folders: dict[str, Path], rows_of: Any) -> str:
    """A table: method x condition, Avoid % pooled over the scenarios [Wilson 95 %]."""
    data: dict[str, dict[str, tuple[int, int]]] = {}
    seeds, runs = set(), set()
    for cond, f in folders.items():
        meta = json.loads((f / "run.json").read_text()) if (f / "run.json").exists() else {}
        seeds.add(str(meta.get("base_seed", "?")))
        runs.add(str(meta.get("runs", "?")))
        for r in rows_of(f):
            k, n = data.setdefault(r["method"], {}).get(cond, (0, 0))
            data[r["method"]][cond] = (k + int(bool(r["success"])), n + 1)
    conds = list(folders)
    md = [
        f"Held-out evaluation (`make heldout`): base seed {', '.join(sorted(seeds))} (never "
        f"used in training, tuning or the tables above), {', '.join(sorted(runs))} runs per "
        "scenario; Avoid % over the three scenarios pooled [Wilson 95 % interval]; "
        "per-scenario figures in `results/heldout/CONDITION/report.md`.",
        "",
        "| method | " + " | ".join(conds) + " |",
        "|---|" + "---|" * len(conds),
    ]
    for m, by in data.items():
        cells = []
        for c in conds:
            if c not in by:
                cells.append("not run")
                continue
            k, n = by[c]
            lo, hi = wilson_interval(k, n)
            cells.append(f"{100 * k / n:.0f} [{100 * lo:.0f}, {100 * hi:.0f}]")
        md.append(f"| {paper.LABELS.get(m, m)} | " + " | ".join(cells) + " |")
    md += ["", "Conditions:", ""]
    md += [f"- `{c}`: {CONDITIONS[c][0]}" for c in conds]
    return "\n".join(md) + "\n"
