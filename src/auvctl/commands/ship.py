"""``auvctl ship METHOD RUN...``: choose one training run by a fixed rule and copy its
policy, with every run's curves, into ``models/METHOD/`` (what ``compare`` loads).

Rule: the run whose best periodic evaluation on the ``train-eval`` seeds (mean success
over its scenarios) is highest, ties to the lowest seed; its ``best_policy`` (the policy
of that evaluation) is shipped.  ``compare``'s seeds never enter the choice.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

RULE = (
    "highest best mean train-eval success over the run's periodic evaluations, ties to "
    "the lowest seed; ships that run's best_policy (never compare's seeds)"
)


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help="the method the runs trained (e.g. hdao)")
    sp.add_argument("runs", nargs="+", help="training folders (runs/train/METHOD-seedS)")
    sp.add_argument("--models", default="models", help="the models folder (default models)")
    return run


def _score(folder: Path) -> dict[str, Any]:
    cfg_path, ev_path = folder / "config.json", folder / "eval.csv"
    if not cfg_path.exists() or not ev_path.exists():
        raise UserError(f"{folder} is not a training folder (needs config.json and eval.csv)")
    if not (folder / "best_policy.json").exists():
        raise UserError(f"{folder} has no best_policy yet; train it further")
    cfg = json.loads(cfg_path.read_text())
    by_eval: dict[int, list[float]] = {}
    with ev_path.open() as fh:
        for r in csv.DictReader(fh):
            by_eval.setdefault(int(r["step"]), []).append(float(r["success_rate"]))
    means = {s: sum(v) / len(v) for s, v in by_eval.items()}
    best_step = max(means, key=lambda s: (means[s], -s))
    last = max(means)
    return {
        "run": str(folder),
        "seed": int(cfg["seed"]),
        "method": cfg.get("method"),
        "best_success": means[best_step],
        "best_step": best_step,
        "final_step": last,
        "final_success": means[last],
    }


def run(args: argparse.Namespace) -> int:
    folders = [Path(r) for r in args.runs]
    scores = [_score(f) for f in folders]
    wrong = [s for s in scores if s["method"] != args.method]
    if wrong:
        raise UserError(f"{wrong[0]['run']} trained {wrong[0]['method']!r}, not {args.method!r}")
    chosen = max(scores, key=lambda s: (s["best_success"], -s["seed"]))
    dest = Path(args.models) / args.method
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "curves").mkdir(parents=True)
    src = Path(chosen["run"])
    for ext in ("json", "safetensors"):
        shutil.copyfile(src / f"best_policy.{ext}", dest / f"policy.{ext}")
    for s in scores:
        c = dest / "curves" / f"seed{s['seed']}"
        c.mkdir()
        for name in ("config.json", "train.csv", "eval.csv"):
            if (Path(s["run"]) / name).exists():
                shutil.copyfile(Path(s["run"]) / name, c / name)
    (dest / "selection.json").write_text(
        json.dumps({"rule": RULE, "chosen_seed": chosen["seed"], "candidates": scores}, indent=1)
        + "\n"
    )
    print(
        f"ship: {args.method} seed {chosen['seed']} (best train-eval success "
        f"{100 * chosen['best_success']:.0f} % at step {chosen['best_step']}) -> {dest}/policy.*"
        f"; curves of {len(scores)} seed(s) in {dest}/curves"
    )
    return 0
