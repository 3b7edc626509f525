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
from datetime import UTC, datetime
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


def write_bench_blocks(bench: dict[str, Any], files: list[str]) -> None:
    """Rewrite the bench block of every file in ``files`` from ``bench``."""
    from auvctl.evaluation.blocks import bench_markdown, update_blocks

    for f in files:
        path = Path(f)
        try:
            text, _ = update_blocks(path.read_text(), {"bench": bench_markdown(bench)})
            path.write_text(text)
        except (OSError, ValueError) as exc:
            raise UserError(f"--readme {path}: {exc}") from None
        print(f"bench: table rewritten in {path}")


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


def machine_entry(
    results: dict[str, Any], command: str, load: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One machine's entry of bench.json: its CPU, the platform line ``auvctl compare``
    prints, when, which code, the load average before and after (``load``), and the
    figures per target."""
    from auvctl import __version__
    from auvctl.evaluation.reproducibility import platform_line
    from auvctl.provenance import git_commit

    line = platform_line()
    cpu = line.removeprefix("platform: ").split(" (", 1)[0]
    return {
        "cpu": cpu,
        "platform": line,
        "date": datetime.now(UTC).strftime("%Y-%m-%d"),
        "auvctl_version": __version__,
        "git_commit": git_commit(),
        "command": command,
        "load_avg": load or {},
        "results": results,
    }


def record(path: Path, entry: dict[str, Any]) -> dict[str, Any]:
    """Write ``entry`` into the bench file at ``path``, replacing the entry of the same CPU
    and keeping every other machine's; returns the file's content."""
    data: dict[str, Any] = {"machines": []}
    if path.exists():
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise UserError(f"--out {path}: not a bench file ({exc})") from None
        if not isinstance(data, dict) or not isinstance(data.get("machines"), list):
            raise UserError(f"--out {path}: not a bench file (no list of machines)")
    others = [m for m in data["machines"] if m.get("cpu") != entry["cpu"]]
    data["machines"] = sorted([*others, entry], key=lambda m: str(m.get("cpu")))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    return data


def run(args: argparse.Namespace) -> int:
    names = list(ALL) if args.target == "all" else [args.target]
    if any(n not in TARGETS for n in names):
        raise UserError(
            f"unknown bench target {args.target!r}; choose from {', '.join(TARGETS)} or all"
        )
    if not 1 <= args.processes <= 64:
        raise UserError("--processes must be between 1 and 64")
    if args.readme and not args.out:
        raise UserError("--readme needs --out (the bench file its table is made from)")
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
        data = record(Path(args.out), machine_entry(results, command, load))
        print(f"bench: recorded in {args.out}")
        write_bench_blocks(data, args.readme)
    return 0
