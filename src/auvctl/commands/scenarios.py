"""``auvctl scenarios``: the scenarios and every parameter they set."""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Callable
from typing import Any


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--json", action="store_true", help="one JSON object for scripts")
    return run


def _flat(prefix: str, value: Any, out: dict[str, Any]) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _flat(f"{prefix}.{k}" if prefix else k, v, out)
    else:
        out[prefix] = value


def run(args: argparse.Namespace) -> int:
    from auvctl.world import SCENARIOS

    data = {name: sc.as_dict() for name, sc in SCENARIOS.items()}
    if args.json:
        print(json.dumps(data, indent=1, default=str))
        return 0
    for name, sc in SCENARIOS.items():
        print(f"{name}: {sc.description}")
        flat: dict[str, Any] = {}
        _flat("", data[name], flat)
        for k, v in flat.items():
            if k in ("name", "description"):
                continue
            if isinstance(v, float) and ("elev" in k or "heading_error" in k) and "sigma" not in k:
                v = f"{v:.4g} rad ({math.degrees(v):.3g} deg)"
            print(f"  {k:<36} {v}")
        print()
    return 0
