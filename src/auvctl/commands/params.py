"""``auvctl params``: the model parameters with units and sources."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--json", action="store_true", help="one JSON object for scripts")
    sp.add_argument("--markdown", action="store_true", help="a Markdown table (docs/model.md)")
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.model import REMUS100

    if args.json:
        print(
            json.dumps(
                {
                    k: {
                        "value": p.value,
                        "unit": p.unit,
                        "source": p.source,
                        "description": p.description,
                    }
                    for k, p in REMUS100.items()
                },
                indent=1,
            )
        )
        return 0
    if args.markdown:
        print("| symbol | value | unit | source | description |")
        print("|---|---:|---|---|---|")
        for k, p in REMUS100.items():
            desc = p.description.replace("|", "\\|")
            print(f"| `{k}` | {p.value:.6g} | {p.unit} | {p.source} | {desc} |")
        return 0
    w = max(len(k) for k in REMUS100)
    for k, p in REMUS100.items():
        print(f"{k:<{w}}  {p.value:>12.6g}  {p.unit:<14} {p.source:<24} {p.description}")
    return 0
