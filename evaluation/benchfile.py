"""The bench file (``results/bench.json``): one entry per machine, each named by its CPU.

``auvctl bench all --out FILE [--readme PAGE ...]`` (``make bench``) records its figures
here under the CPU and the platform line ``auvctl compare`` prints
(:func:`auvctl.evaluation.reproducibility.platform_line`), keeping the entries of other
machines, and rewrites the ``bench`` block of each PAGE from the file
(:func:`auvctl.evaluation.blocks.bench_markdown`): a figure is never shown without its
machine, and two machines' figures never share a column.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

__all__ = ["check_pages", "machine_entry", "record", "record_run", "write_bench_blocks"]


def machine_entry(
    results: dict[str, Any], command: str, load: dict[str, Any] | None = None
) -> dict[str, Any]:
    """One machine's entry: its CPU, the platform line, the date (UTC), the code (version
    and commit), the command, the load averages before and after the run (``load``) and
    the figures per bench target (``results``, as ``auvctl bench TARGET --json`` prints
    them: times in us or ms, rates per second)."""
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


def check_pages(pages: list[str]) -> None:
    """UserError now, before anything is measured, unless every page can take the table."""
    from auvctl.evaluation.blocks import read_targets

    read_targets(pages, ("bench",))


def write_bench_blocks(bench: dict[str, Any], files: list[str]) -> None:
    """Rewrite the bench block of every file in ``files`` from ``bench``."""
    from auvctl.evaluation.blocks import bench_markdown, read_targets, write_targets

    write_targets(read_targets(files, ("bench",)), {"bench": bench_markdown(bench)}, "bench")


def record_run(
    path: Path,
    results: dict[str, Any],
    command: str,
    load: dict[str, Any] | None,
    pages: list[str],
) -> None:
    """``auvctl bench ... --out PATH --readme PAGE``: record this machine's figures, then
    rewrite the pages' tables from the whole file."""
    data = record(path, machine_entry(results, command, load))
    print(f"bench: recorded in {path}")
    write_bench_blocks(data, pages)
