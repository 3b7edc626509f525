"""What every trainer's run folder shares: the CSV curves, the evaluation columns that
``auvctl plot curves`` and ``auvctl ship`` read, the configuration check on resume, and
``--set`` overrides of a configuration."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

#: eval.csv: one row per periodic evaluation and scenario (train-eval seeds)
EVAL_COLUMNS = (
    "update",
    "step",
    "wall_s",
    "scenario",
    "success_rate",
    "collision_rate",
    "mean_return",
    "episodes",
)


def append_row(path: Path, columns: tuple[str, ...], row: dict[str, Any]) -> None:
    """Append ``row`` to the CSV ``path`` (header first if the file is new)."""
    new = not path.exists()
    with path.open("a", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        if new:
            w.writerow(columns)
        w.writerow([row[c] for c in columns])


def resume_identity(config: dict[str, Any]) -> dict[str, Any]:
    """What must match to resume: the configuration as JSON, less the step budget."""
    d = json.loads(json.dumps(config))
    d.pop("total_steps", None)
    return d


def with_overrides(base: dict[str, Any], overrides: dict[str, Any] | None) -> dict[str, Any]:
    """``base`` (a configuration as a dict) with ``overrides``; unknown keys: TypeError."""
    unknown = sorted(set(overrides or {}) - set(base))
    if unknown:
        raise TypeError(f"unknown training setting {unknown[0]!r}")
    return {**base, **(overrides or {})}


def configure(
    default: Any,
    seed: int,
    scenarios: tuple[str, ...],
    steps: int | None,
    overrides: dict[str, Any] | None,
) -> Any:
    """A trainer's configuration: ``default`` (a configuration dataclass with ``as_dict`` /
    ``from_dict``) with ``--set`` overrides, the seed, the scenarios and the step budget.
    Unknown settings raise TypeError."""
    cfg = type(default).from_dict(with_overrides(default.as_dict(), overrides))
    cfg = dataclasses.replace(cfg, seed=seed, scenarios=scenarios)
    return cfg if steps is None else dataclasses.replace(cfg, total_steps=steps)


def parse_sets(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` strings (VALUE as JSON, else a string) -> overrides."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise UserError(f"--set {item!r}: expected KEY=VALUE")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out
