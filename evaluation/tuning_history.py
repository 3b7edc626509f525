"""The hand-tuned settings of the past (``tuning_history.toml`` beside this file), which
``auvctl tune`` counts against each method's budget: in-space entries run as trials,
out-of-space entries count with no objective."""

from __future__ import annotations

import tomllib
from functools import cache
from pathlib import Path
from typing import Any

HISTORY_FILE = Path(__file__).with_name("tuning_history.toml")


@cache
def history() -> dict[str, list[dict[str, Any]]]:
    """Method -> its history entries (``name``, ``params`` or ``set``, ``steps``), checked
    against the search spaces."""
    from auvctl.evaluation.search_space import FAMILY, default_params, space

    data = tomllib.loads(HISTORY_FILE.read_text())
    for method, entries in data.items():
        knobs = {p.name: p for p in space(FAMILY[method] or method)}
        for e in entries:
            if ("params" in e) == ("set" in e):
                raise ValueError(f"{HISTORY_FILE.name}: {e['name']!r} needs params or set")
            for k, v in e.get("params", {}).items():
                if k not in knobs or not knobs[k].contains(v):
                    raise ValueError(f"{HISTORY_FILE.name}: {e['name']!r}: {k}={v!r} not in space")
            if "params" in e:
                e["params"] = {**default_params(FAMILY[method] or method), **e["params"]}
    return data


def in_space_history(method: str) -> list[dict[str, Any]]:
    """Entries a study runs as trials (full parameter points)."""
    return [e for e in history().get(method, []) if "params" in e]


def out_of_space_history(method: str) -> list[dict[str, Any]]:
    """Entries that count as trials with no tune-eval objective."""
    return [e for e in history().get(method, []) if "set" in e]
