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
import re
from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from auvctl.env import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.errors import UserError
from auvctl.evaluation.compare import CompareSettings, run_compare

# the defaults live in a module that imports nothing (re-exported here)
from auvctl.evaluation.robustness_settings import ROBUSTNESS_RUNS as ROBUSTNESS_RUNS
from auvctl.evaluation.robustness_settings import ROBUSTNESS_SEED as ROBUSTNESS_SEED
from auvctl.evaluation.robustness_settings import SWEEP_NAMES
from auvctl.world.scenarios import SCENARIOS, get_scenario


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


def _sonar(p_detect: float, false_rate: float, bearing_deg: float) -> dict[str, Any]:
    """A sonar worse than the default: detection probability, false contacts per ping and
    bearing noise (deg, 1-sigma)."""
    return {"mode": "sonar", "p_detect": p_detect, "false_rate": false_rate,
            "sigma_bearing": math.radians(bearing_deg)}  # fmt: skip


SWEEPS: dict[str, Sweep] = {
    s.name: s
    for s in (
        Sweep(
            "mismatch",
            "mismatch.level",
            (0.0, 0.1, 0.2, 0.3),
            ("0", "0.1", "0.2", "0.3"),
            "plant parameters off by up to (share)",
        ),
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
            "density",
            "obstacles.count",
            ((6, 8), (10, 12), (14, 16)),
            ("6-8", "10-12", "14-16"),
            "obstacles per episode",
        ),
        Sweep(
            "pursuers",
            "obstacles.pursuit_fraction",
            (0.0, 0.25, 0.5, 1.0),
            ("0", "0.25", "0.5", "1"),
            "share of moving obstacles pursuing",
        ),
        Sweep(
            "gate",
            "obstacles.gate_gap",
            (0.0, 6.0, 4.0, 2.5),
            ("none", "6", "4", "2.5"),
            "gate across the path: gap (m)",
        ),
        Sweep(
            "sensing",
            "sonar",
            (
                {"mode": "perfect"},
                {"mode": "sonar"},  # the sonar's defaults (docs/scenarios.md)
                _sonar(p_detect=0.7, false_rate=1.0, bearing_deg=2.0),
                _sonar(p_detect=0.5, false_rate=2.0, bearing_deg=3.0),
            ),
            ("perfect", "sonar", "poor", "bad"),
            "obstacles seen: perfect, or sonar of falling quality",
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
assert tuple(SWEEPS) == SWEEP_NAMES, "robustness_settings.SWEEP_NAMES is out of date"


#: the scenario parts whose fields ``--sweep`` may vary (besides numeric scenario fields)
SWEEPABLE_PARTS = ("faults", "current_knowledge", "obstacles", "mismatch", "sonar")
_LABEL = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]*")


def parse_sweep(text: str) -> Sweep:
    """``KEY=V1,V2,...`` -> a custom sweep named after KEY; every level is checked by
    building its scenarios, an episode and an environment (UserError if one fails)."""
    key, sep, values = text.partition("=")
    key = key.strip()
    labels = tuple(v.strip() for v in values.split(",") if v.strip())
    if not sep or not key or not labels:
        raise UserError(f"--sweep {text!r}: write KEY=V1,V2,... (e.g. faults.delay=0,0.3)")
    for lab in labels:
        if not _LABEL.fullmatch(lab):
            raise UserError(f"--sweep {text!r}: {lab!r} may hold only letters, digits and ._+-")
    default = _default(key, text)
    sweep = Sweep(key, key, tuple(_convert(v, default, text) for v in labels), labels, key)
    for level in sweep.levels:
        _check_level(sweep, level, text)
    return sweep


def _default(key: str, text: str) -> Any:
    """The static scenario's value of ``key``, if ``--sweep`` may vary it."""
    sc = get_scenario("static")
    head, _, leaf = key.partition(".")
    part = getattr(sc, head, None)
    if leaf and head in SWEEPABLE_PARTS and leaf in {f.name for f in fields(part)}:
        return getattr(part, leaf)
    if not leaf and isinstance(part, int | float) and not isinstance(part, bool):
        return part
    raise UserError(
        f"--sweep {text!r}: cannot sweep {key}; sweep a field of "
        f"{', '.join(SWEEPABLE_PARTS)} (faults.delay) or a numeric scenario field"
    )


def _convert(label: str, default: Any, text: str) -> Any:
    """A level's label as a value of the default's type (a number for a tuple: repeated)."""
    if isinstance(default, tuple):
        return tuple(_convert(label, d, text) for d in default)
    if isinstance(default, bool):
        if label.lower() not in ("true", "false", "yes", "no"):
            raise UserError(f"--sweep {text!r}: {label!r} must be true or false")
        return label.lower() in ("true", "yes")
    if isinstance(default, str):
        return label
    try:
        v = float(label)
    except ValueError:
        raise UserError(f"--sweep {text!r}: {label!r} is not a number") from None
    if not math.isfinite(v):
        raise UserError(f"--sweep {text!r}: {label!r} is not a finite number")
    if isinstance(default, int):
        if v != int(v):
            raise UserError(f"--sweep {text!r}: {label!r} must be a whole number")
        return int(v)
    return v


def _check_level(sweep: Sweep, level: Any, text: str) -> None:
    try:
        for name in SCENARIOS:
            sc = get_scenario(name).with_overrides(**sweep.overrides(level))
            core = AUVAvoidCore(make_config(sc), n=1)
            core.reset_env(0, 0)
    except (TypeError, ValueError, IndexError, AttributeError, RuntimeError) as exc:
        raise UserError(f"--sweep {text!r}: {exc}") from None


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
    method_options: dict[str, dict[str, Any]] | None = None,
) -> dict[str, int]:
    """Run every level of every sweep (each a resumable compare); episodes run per folder.
    ``method_options``: options of the methods' factories (``{"hdao": {"weights": F}}``)."""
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
                    method_options=method_options,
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
