"""``auvctl models``: the shipped weights, how each was chosen and how long it trained."""

from __future__ import annotations

import argparse
import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.training.models import models_dir


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--models", default=None, help="models folder (default: the repository's)")
    sp.add_argument("--json", action="store_true", help="print JSON")
    sp.add_argument(
        "--per-method",
        action="store_true",
        help="one row per method: every seed's own choice (ship's rule) and the shipped one",
    )
    return run


def per_method(folder: Path) -> list[str]:
    """Markdown rows: each method's seeds by ship's re-evaluation (their own choice)."""
    import statistics

    out = [
        "| method | seeds | each seed's own choice, mean success % (ship's re-evaluation) "
        "| median seed % | shipped: seed, policy, % |",
        "|---|---|---|---|---|",
    ]
    for sel_path in sorted(folder.glob("*/selection.json")):
        sel = json.loads(sel_path.read_text())
        own = {d["seed"]: d["mean_success"] for d in sel.get("seeds", [])}
        if not own:  # shipped before every seed's choice was kept
            own = {c["seed"]: max(r["mean_success"] for r in c["reevaluated"])
                   for c in sel["candidates"] if c.get("reevaluated")}  # fmt: skip
        vals = [own[k] for k in sorted(own)]
        out.append(
            f"| {sel_path.parent.name} | {len(vals)} | "
            + ", ".join(f"{100 * v:.1f}" for v in vals)
            + f" | {100 * statistics.median(vals):.1f} | {sel['chosen_seed']}, "
            f"{sel['chosen_policy']}, {100 * sel['chosen_mean_success']:.1f} |"
        )
    return out


def _last_wall(curves: Path) -> tuple[float, int]:
    rows = (
        list(csv.DictReader((curves / "train.csv").open()))
        if (curves / "train.csv").exists()
        else []
    )
    if not rows:
        return float("nan"), 0
    return float(rows[-1]["wall_s"]), int(rows[-1]["step"])


def weights_version(folder: Path) -> str | None:
    """The citable version of the weights in ``folder`` (its ``VERSION`` file: the date the
    set was last shipped, YYYY.MM.DD), or None where it has none."""
    f = folder / "VERSION"
    try:
        text = f.read_text().strip()
    except OSError:
        return None
    return text or None


def summary(folder: Path) -> list[dict[str, Any]]:
    out = []
    for sel_path in sorted(folder.glob("*/selection.json")):
        sel = json.loads(sel_path.read_text())
        method = sel_path.parent.name
        for c in sel["candidates"]:
            wall, steps = _last_wall(sel_path.parent / "curves" / f"seed{c['seed']}")
            out.append(
                {
                    "method": method,
                    "seed": c["seed"],
                    "shipped": c["seed"] == sel["chosen_seed"],
                    "env_steps": steps,
                    "wall_s": wall,
                    "best_train_eval_success": c["best_success"],
                    "best_step": c["best_step"],
                    "final_train_eval_success": c["final_success"],
                    # ship's second look: {policy: mean success} on more train-eval episodes
                    "reevaluated": {
                        r["policy"]: r["mean_success"] for r in c.get("reevaluated", [])
                    },
                    "reevaluated_episodes": sel.get("episodes_per_scenario"),
                    "shipped_policy": sel.get("chosen_policy")
                    if c["seed"] == sel["chosen_seed"]
                    else None,
                }
            )
    return out


def run(args: argparse.Namespace) -> int:
    folder = Path(args.models) if args.models else models_dir()
    if not folder.is_dir():
        raise UserError(f"--models {folder}: no such folder (give a models folder)")
    rows = summary(folder)
    if args.per_method:
        print("\n".join(per_method(folder)))
        return 0
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    if not rows:
        print(f"models: no shipped weights in {folder} (train and `auvctl ship` them)")
        return 0
    version = weights_version(folder)
    print(f"weights version {version or 'unknown (no VERSION file)'} ({folder})")
    print(
        "| method | seed | shipped | env steps | wall (min) | best periodic train-eval success "
        "(at step) | final periodic | re-evaluated by ship: best_policy / final policy |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        rev = r["reevaluated"]
        again = " / ".join(
            f"{100 * rev[k]:.0f} %" if k in rev else "-" for k in ("best_policy", "policy")
        )
        if rev:
            again += f" ({r['reevaluated_episodes']} episodes per scenario)"
        shipped = (
            f"yes ({r['shipped_policy']})"
            if r["shipped_policy"]
            else ("yes" if r["shipped"] else "")
        )
        print(
            f"| {r['method']} | {r['seed']} | {shipped} | "
            f"{r['env_steps']:,} | {r['wall_s'] / 60:.1f} | "
            f"{100 * r['best_train_eval_success']:.0f} % ({r['best_step']:,}) | "
            f"{100 * r['final_train_eval_success']:.0f} % | {again or '-'} |"
        )
    return 0
