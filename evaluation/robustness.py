"""The robustness tier: every method under graded degradations of the world, one
``auvctl compare`` per level (``auvctl robustness``; report: :mod:`.robustness_report`).

A **sweep** varies one scenario setting over levels (``faults.delay`` = 0, 0.2, 0.4,
0.6 s, ...).  Each level is a compare folder ``OUT/SWEEP/LEVEL/`` on the same episodes
(common random numbers: the base seed, the scenarios and the runs are those of every
other level); every level that leaves the scenarios as they are is the one folder
``OUT/nominal/``.  Each folder resumes like any compare folder.  Distributions and
reasons of the settings: docs/scenarios.md; the tier: docs/robustness.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.evaluation.compare import CompareSettings, run_compare
from auvctl.world.scenarios import SCENARIOS, get_scenario

#: base seed of the robustness runs: never used by training, tuning, compare's tables
#: (2026) or the held-out runs (9001)
ROBUSTNESS_SEED = 4242
ROBUSTNESS_RUNS = 50


@dataclass(frozen=True)
class Sweep:
    """One setting (a dotted path into the scenario) over levels, each with a label."""

    name: str
    path: str  # e.g. faults.delay
    levels: tuple[Any, ...]
    labels: tuple[str, ...]
    axis: str  # the x-axis label of the figure, with its unit

    def overrides(self, level: Any) -> dict[str, Any]:
        """Scenario overrides of one level (``{"faults": {"delay": 0.2}}``)."""
        head, _, leaf = self.path.partition(".")
        return {head: {leaf: level}} if leaf else {head: level}


SWEEPS: dict[str, Sweep] = {
    s.name: s
    for s in (
        Sweep(
            "actuator-delay",
            "faults.delay",
            (0.0, 0.2, 0.4, 0.6),
            ("0", "0.2", "0.4", "0.6"),
            "actuation delay (s)",
        ),
        Sweep(
            "fin-rate",
            "faults.fin_rate_scale",
            (1.0, 0.5, 0.25, 0.1),
            ("1", "0.5", "0.25", "0.1"),
            "fin slew rate (x 30 deg/s)",
        ),
        Sweep(
            "thrust",
            "faults.thrust_scale",
            ((1.0, 1.0), (0.7, 0.7), (0.5, 0.5), (0.3, 0.3)),
            ("1", "0.7", "0.5", "0.3"),
            "thrust delivered (share)",
        ),
        Sweep(
            "stuck-fin",
            "faults.stuck_fin",
            (False, True),
            ("no", "yes"),
            "a fin stuck at 5-30 s",
        ),
        Sweep(
            "current-knowledge",
            "current_knowledge.mode",
            ("truth", "estimate", "none"),
            ("truth", "estimate", "none"),
            "current told to the controller",
        ),
    )
}


def parse_sweep(text: str) -> Sweep:
    """``KEY=V1,V2,...`` (numbers, or words) -> a custom sweep named after KEY."""
    key, sep, values = text.partition("=")
    key = key.strip()
    labels = tuple(v.strip() for v in values.split(",") if v.strip())
    if not sep or not key or not labels:
        raise UserError(f"--sweep {text!r}: write KEY=V1,V2,... (e.g. faults.delay=0,0.3)")
    head, _, leaf = key.partition(".")
    default = getattr(getattr(get_scenario("static"), head, None), leaf, None) if leaf else None
    levels = tuple(_value(v) for v in labels)
    if isinstance(default, tuple):  # a range setting: one value is the range (v, v)
        levels = tuple((v,) * len(default) if isinstance(v, float) else v for v in levels)
    sweep = Sweep(key, key, levels, labels, key)
    for level in levels:  # a bad key or value fails here, before anything runs
        try:
            get_scenario("static").with_overrides(**sweep.overrides(level))
        except (TypeError, ValueError) as exc:
            raise UserError(f"--sweep {text!r}: {exc}") from None
    return sweep


def _value(text: str) -> Any:
    if text.lower() in ("true", "false"):
        return text.lower() == "true"
    try:
        v = float(text)
    except ValueError:
        return text
    if not math.isfinite(v):
        raise UserError(f"--sweep: {text!r} is not a finite number")
    return v


def level_folder(out: Path, sweep: Sweep, index: int) -> Path:
    """The compare folder of a level: ``OUT/nominal`` if it changes no scenario."""
    ov = sweep.overrides(sweep.levels[index])
    if all(get_scenario(s).with_overrides(**ov) == get_scenario(s) for s in SCENARIOS):
        return out / "nominal"
    return out / sweep.name / sweep.labels[index]


def run_robustness(
    sweeps: list[Sweep],
    methods: list[str],
    scenarios: list[str],
    runs: int,
    seed: int,
    out: Path,
    workers: int = 0,
    log: Callable[[str], None] = print,
) -> dict[str, int]:
    """Run every level of every sweep (each a resumable compare); episodes run per folder."""
    done: dict[str, int] = {}
    for sw in sweeps:
        for i, label in enumerate(sw.labels):
            folder = level_folder(out, sw, i)
            if str(folder) in done:
                continue
            log(f"robustness: {sw.name} = {label} -> {folder}")
            res = run_compare(
                CompareSettings(
                    scenarios=scenarios,
                    methods=methods,
                    runs=runs,
                    seed=seed,
                    out=folder,
                    workers=workers,
                    trajectory_runs=0,
                    progress=False,
                    scenario_overrides=sw.overrides(sw.levels[i]) or None,
                    condition="nominal" if folder.name == "nominal" else f"{sw.path}={label}",
                ),
                log=log,
            )
            done[str(folder)] = int(res["episodes_run"])
    return done
