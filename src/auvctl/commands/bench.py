"""``auvctl bench TARGET``: performance figures, for people or (``--json``) scripts.

Targets are looked up by name in :data:`TARGETS` ("module:function") and imported
lazily; later subsystems (env, mpc, train) add theirs here.  ``auvctl bench all --out
results/bench.json`` (``make bench``) runs :data:`ALL` and records them under this
machine's CPU, beside the figures other machines recorded in the same file (never mixed:
one entry per CPU), so that every table made from it (``auvctl report results --readme
README.md``) says where each figure was measured.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

#: name -> "module:function"; the function takes the parsed args and returns
#: (JSON-able result dict, text for people)
TARGETS: dict[str, str] = {
    "sim": "auvctl.sim.bench:bench_sim",
    "env": "auvctl.env.bench:bench_env",
    "mpc": "auvctl.baselines.rmpc.bench:bench_mpc",
    "train": "auvctl.hdao.bench:bench_train",
}
#: writes ``--out`` and the ``--readme`` tables (:func:`auvctl.evaluation.benchfile.record_run`)
RECORD = "auvctl.evaluation.benchfile:record_run"
#: what ``auvctl bench all`` runs (train is left out: minutes, and it needs torch)
ALL = ("sim", "env", "mpc")


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("target", help=f"what to measure: {', '.join(TARGETS)}, or all")
    sp.add_argument("--json", action="store_true", help="print one JSON object")
    sp.add_argument("--quick", action="store_true", help="fewer repetitions (smoke test)")
    sp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="bench train: a training setting of the PPO family (as auvctl train --set)",
    )
    sp.add_argument(
        "--processes",
        type=int,
        default=1,
        help="bench train: also run the PPO-family figures in N processes at once (the "
        "throughput of N seeds training side by side; default 1: off)",
    )
    sp.add_argument(
        "--out",
        metavar="FILE",
        help="also record the figures in FILE (JSON, e.g. results/bench.json) under this "
        "machine's CPU, keeping other machines' entries",
    )
    sp.add_argument(
        "--readme",
        action="append",
        default=[],
        metavar="FILE",
        help="with --out: also rewrite FILE's bench block from it (repeatable)",
    )
    return run


def _measure(name: str, args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    mod, func = TARGETS[name].split(":")
    result: dict[str, Any]
    result, text = getattr(importlib.import_module(mod), func)(args)
    return result, text


def load_average() -> list[float] | None:
    """The 1, 5 and 15 minute load averages (None where the system has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:  # pragma: no cover - not on Linux or macOS
        return None


def run(args: argparse.Namespace) -> int:
    names = list(ALL) if args.target == "all" else [args.target]
    if any(n not in TARGETS for n in names):
        raise UserError(
            f"unknown bench target {args.target!r}; choose from {', '.join(TARGETS)} or all"
        )
    if not 1 <= args.processes <= 64:
        raise UserError("--processes must be between 1 and 64")
    if args.set and "train" not in names:
        raise UserError(f"--set goes with bench train; bench {args.target} takes no settings")
    if args.readme and not args.out:
        raise UserError("--readme needs --out (the bench file its table is made from)")
    if args.readme:  # the pages are checked before anything is measured
        mod, _ = RECORD.split(":")
        importlib.import_module(mod).check_pages(args.readme)
    results, texts = {}, []
    before = load_average()
    for name in names:
        results[name], text = _measure(name, args)
        texts.append(text)
    one = results[names[0]] if len(names) == 1 else results
    print(json.dumps(one) if args.json else "\n".join(texts))
    if args.out:
        command = f"auvctl bench {args.target}{' --quick' * args.quick} --out {args.out}"
        load = {"before": before, "after": load_average()}
        # the bench file and the tables made from it belong to the harness (evaluation/):
        # reached by name, as the targets are, so the core imports none of it
        mod, func = RECORD.split(":")
        getattr(importlib.import_module(mod), func)(Path(args.out), results, command, load,
                                                    args.readme)  # fmt: skip
    return 0
