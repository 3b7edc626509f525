"""``auvctl bench TARGET``: performance figures, for people or (``--json``) scripts.

Targets are looked up by name in :data:`TARGETS` ("module:function") and imported
lazily; later subsystems (env, mpc, train) add theirs here.
"""

from __future__ import annotations

import argparse
import importlib
import json
from collections.abc import Callable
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


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("target", help=f"what to measure: {', '.join(TARGETS)}")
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
    return run


def run(args: argparse.Namespace) -> int:
    target = TARGETS.get(args.target)
    if target is None:
        raise UserError(f"unknown bench target {args.target!r}; choose from {', '.join(TARGETS)}")
    if not 1 <= args.processes <= 64:
        raise UserError("--processes must be between 1 and 64")
    if args.set and args.target != "train":
        raise UserError(f"--set goes with bench train; bench {args.target} takes no settings")
    mod, func = target.split(":")
    result: dict[str, Any]
    result, text = getattr(importlib.import_module(mod), func)(args)
    print(json.dumps(result) if args.json else text)
    return 0
