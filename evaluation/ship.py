"""``auvctl ship METHOD RUN...``: choose one training run's policy by a fixed rule and
copy it, with every run's curves, into ``models/METHOD/`` (what ``compare`` loads).

Rule: every run's ``best_policy`` (its best periodic evaluation) and final ``policy`` are
evaluated again through the comparison harness (the controllers ``compare`` runs, the
same episode runner) on ``--episodes`` "train-eval" episodes per training scenario (seeds
``episode_seed("train-eval", 0, S, i)``, i < episodes; the periodic evaluations used the
first 10), and the candidate with the highest mean success is shipped; ties go to the
lowest seed, then to the later policy.  The periodic evaluations' 10 episodes per
scenario are too few to choose by: the best of ~65 noisy evaluations is optimistic.
``compare``'s seeds never enter the choice.

Every run's own choice by the same rule (its best_policy or final policy) is copied too,
to ``models/METHOD/seeds/seedS/policy.*``: the across-seed evaluation runs them all on
compare's episodes as ``METHOD-seedS`` (evaluation, never selection; docs/evaluation.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from auvctl import __version__
from auvctl.errors import UserError

RULE = (
    "each run's best_policy and final policy re-evaluated by the harness on {episodes} "
    "train-eval episodes per scenario; highest mean success, ties to the lowest seed, then "
    "the later policy (never compare's seeds)"
)
CANDIDATES = ("best_policy", "policy")


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help="the method the runs trained (e.g. hdao)")
    sp.add_argument("runs", nargs="+", help="training folders (runs/train/METHOD-seedS)")
    sp.add_argument("--models", default="models", help="the models folder (default models)")
    sp.add_argument(
        "--episodes",
        type=int,
        default=100,
        help="train-eval episodes per scenario for each candidate (default 100)",
    )
    sp.add_argument("--workers", type=int, default=0, help="worker processes (default: cores)")
    sp.add_argument(
        "--dry-run", action="store_true", help="evaluate and print the candidates; copy nothing"
    )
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


def _step(policy: Path) -> int | str:
    try:
        return int(json.loads(policy.with_suffix(".json").read_text())["meta"]["step"])
    except (OSError, KeyError, ValueError):
        return "?"


def reevaluate(
    method: str, policy: Path, scenarios: list[str], episodes: int, workers: int
) -> dict[str, float]:
    """Success rate per scenario of ``policy`` (weights path without suffix) on the first
    ``episodes`` train-eval episodes, run by the harness's episode runner."""
    from auvctl.evaluation.compare import _executor
    from auvctl.evaluation.registry import resolve
    from auvctl.evaluation.runner import EpisodeTask
    from auvctl.seeds import episode_seed
    from auvctl.world.scenarios import get_scenario

    spec = resolve(method, {"weights": str(policy)})
    tasks = [
        EpisodeTask(spec, get_scenario(sc), i, episode_seed("train-eval", 0, sc, i))
        for sc in scenarios
        for i in range(episodes)
    ]
    wins: dict[str, int] = dict.fromkeys(scenarios, 0)
    run_all, shutdown = _executor("process", workers or (os.cpu_count() or 1))
    try:
        for res in run_all(tasks):
            wins[res.row["scenario"]] += int(res.row["success"])
    finally:
        shutdown()
    return {sc: wins[sc] / episodes for sc in scenarios}


def _copy_seed_choices(
    scores: list[dict[str, Any]], cands: list[dict[str, Any]], models: Path, method: str
) -> dict[int, dict[str, Any]]:
    """Every run's own choice by the same rule, to ``models/METHOD/seeds/seedS/policy.*``."""
    from auvctl.training.models import seed_policy_path

    per_seed = {}
    for s in scores:
        own = max((c for c in cands if c["run"] == s["run"]),
                  key=lambda c: (c["mean_success"], c["order"]))  # fmt: skip
        per_seed[s["seed"]] = own
        stem = seed_policy_path(method, s["seed"], models)
        stem.parent.mkdir(parents=True)
        for ext in ("json", "safetensors"):
            shutil.copyfile(Path(s["run"]) / f"{own['policy']}.{ext}", f"{stem}.{ext}")
    return per_seed


def run(args: argparse.Namespace) -> int:
    if args.episodes < 1:
        raise UserError("--episodes must be at least 1")
    folders = [Path(r) for r in args.runs]
    scores = [_score(f) for f in folders]
    wrong = [s for s in scores if s["method"] != args.method]
    if wrong:
        raise UserError(f"{wrong[0]['run']} trained {wrong[0]['method']!r}, not {args.method!r}")
    seeds = [s["seed"] for s in scores]
    if len(set(seeds)) < len(seeds):
        dup = next(sd for sd in seeds if seeds.count(sd) > 1)
        raise UserError(f"two of the runs trained seed {dup}; give each seed's run once")
    cands = []
    for s in scores:
        cfg = json.loads((Path(s["run"]) / "config.json").read_text())
        for k, name in enumerate(CANDIDATES):
            if not (Path(s["run"]) / f"{name}.json").exists():
                continue
            rates = reevaluate(
                args.method, Path(s["run"]) / name, list(cfg["scenarios"]), args.episodes,
                args.workers,
            )  # fmt: skip
            mean = sum(rates.values()) / len(rates)
            cands.append({"seed": s["seed"], "run": s["run"], "policy": name, "order": k,
                          "success": rates, "mean_success": mean})  # fmt: skip
            per = ", ".join(f"{sc} {100 * v:.0f} %" for sc, v in rates.items())
            print(
                f"ship: seed {s['seed']} {name} (step {_step(Path(s['run']) / name)}): "
                f"{100 * mean:.1f} % on {args.episodes} train-eval episodes per scenario ({per})"
            )
    chosen = max(cands, key=lambda c: (c["mean_success"], -c["seed"], c["order"]))
    if args.dry_run:
        print(
            f"ship: would ship seed {chosen['seed']} {chosen['policy']} (--dry-run: nothing copied)"
        )
        return 0
    dest = Path(args.models) / args.method
    if dest.exists():
        shutil.rmtree(dest)
    (dest / "curves").mkdir(parents=True)
    src = Path(chosen["run"])
    for ext in ("json", "safetensors"):
        shutil.copyfile(src / f"{chosen['policy']}.{ext}", dest / f"policy.{ext}")
    per_seed = _copy_seed_choices(scores, cands, Path(args.models), args.method)
    for s in scores:
        c = dest / "curves" / f"seed{s['seed']}"
        c.mkdir()
        for name in ("config.json", "train.csv", "eval.csv"):
            if (Path(s["run"]) / name).exists():
                shutil.copyfile(Path(s["run"]) / name, c / name)
    for s in scores:
        s["reevaluated"] = [
            {k: c[k] for k in ("policy", "success", "mean_success")}
            for c in cands
            if c["run"] == s["run"]
        ]
    (dest / "selection.json").write_text(
        json.dumps(
            {
                "auvctl_version": __version__,
                "rule": RULE.format(episodes=args.episodes),
                "episodes_per_scenario": args.episodes,
                "chosen_seed": chosen["seed"],
                "chosen_policy": chosen["policy"],
                "chosen_mean_success": chosen["mean_success"],
                "seeds": [
                    {
                        "seed": sd,
                        "policy": c["policy"],
                        "mean_success": c["mean_success"],
                        "path": f"seeds/seed{sd}/policy",
                    }
                    for sd, c in sorted(per_seed.items())
                ],
                "candidates": scores,
            },
            indent=1,
        )
        + "\n"
    )
    # the weights' citable version: the date the set in this folder was last shipped
    (Path(args.models) / "VERSION").write_text(datetime.now(UTC).strftime("%Y.%m.%d") + "\n")
    print(
        f"ship: {args.method} seed {chosen['seed']} {chosen['policy']} "
        f"({100 * chosen['mean_success']:.1f} % over {args.episodes} train-eval episodes per "
        f"scenario) -> {dest}/policy.*; every seed's own choice in {dest}/seeds, curves of "
        f"{len(scores)} seed(s) in {dest}/curves"
    )
    return 0
