"""Does a compare run reproduce a reference episodes.csv, and if not, exactly how not.

``auvctl compare --expect FILE`` ends with :func:`expect_line`: byte-identical, or how
many episodes differ in their metrics only and how many in their outcome, the largest
relative difference of a metric, and whether the tables (Tables 4-6 as LaTeX, at the
precision they print) are identical all the same.  :func:`platform_line` says what the
run computed on: the CPU, the instruction-set level of the simulator's build, numpy's
SIMD dispatch and the libraries that can change the last bits (docs/evaluation.md,
"Reproducibility across machines").
"""

from __future__ import annotations

import csv
import io
import math
import platform
from dataclasses import dataclass
from pathlib import Path

from auvctl.evaluation.metrics import METRIC_COLUMNS

KEY = ("method", "scenario", "run")


@dataclass(frozen=True)
class Reproduction:
    """The outcome of comparing two episodes.csv files."""

    identical: bool  # byte for byte
    text: str  # the one line printed


def platform_line() -> str:
    """One line: CPU model, the simulator build's ISA level, numpy's dispatch, versions."""
    import numpy as np

    from auvctl.sim.codegen import isa_level

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

        simd = " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f)) or "baseline"
    except ImportError:  # pragma: no cover - other numpy layouts
        simd = "unknown"
    libc = " ".join(platform.libc_ver()) or "unknown libc"
    return (
        f"platform: {cpu} ({platform.machine()}); simulator build {isa_level()}; "
        f"numpy {np.__version__} dispatch {simd}; {libc}; Python {platform.python_version()}"
    )


def _rows(path: Path) -> dict[tuple[str, ...], dict[str, str]]:
    with path.open(newline="") as fh:
        return {tuple(r[k] for k in KEY): r for r in csv.DictReader(fh)}


def _rel(a: str, b: str) -> float:
    try:
        x, y = float(a), float(b)
    except ValueError:
        return 0.0 if a == b else math.inf
    if x == y or (math.isnan(x) and math.isnan(y)):
        return 0.0
    if not (math.isfinite(x) and math.isfinite(y)):
        return math.inf
    return abs(x - y) / max(abs(x), abs(y))


def _tables(path: Path) -> str:
    from auvctl.evaluation import paper
    from auvctl.evaluation.report import latex_table, load_episode_file, summarise

    summary = summarise(load_episode_file(path))
    methods = list(dict.fromkeys(r["method"] for r in summary))
    order = [m for m in paper.LABELS if m in methods] + [
        m for m in methods if m not in paper.LABELS
    ]
    return latex_table(summary, order, "", "")


def check_expected(path: Path) -> None:
    """UserError unless ``path`` is an episodes.csv written by compare (a regular file
    with compare's columns): ``--expect`` is checked before anything runs."""
    from auvctl.errors import UserError
    from auvctl.evaluation.episodes import EPISODE_COLUMNS, EPISODES_CAP
    from auvctl.safeio import read_text_capped

    if not Path(path).exists():
        raise UserError(f"--expect {path}: no such file (give an episodes.csv to reproduce)")
    text = read_text_capped(Path(path), EPISODES_CAP, f"--expect {path}")
    head = next(csv.reader(io.StringIO(text.split("\n", 1)[0])), [])
    if tuple(head) != EPISODE_COLUMNS:
        raise UserError(
            f"--expect {path} is not an episodes.csv written by this auvctl (its columns "
            "differ); give a compare folder's episodes.csv"
        )


def compare_episode_files(got: Path, expected: Path) -> Reproduction:
    """Byte-identical, or: episodes that differ in metrics only / in outcome, the largest
    relative metric difference, and whether the tables print identically."""
    if not expected.exists():
        return Reproduction(False, f"reproduction: {expected} does not exist; nothing to compare")
    if got.read_bytes() == expected.read_bytes():
        return Reproduction(True, f"reproduction: {got} reproduces {expected} byte for byte")
    ia, ib = _rows(got), _rows(expected)
    common = sorted(set(ia) & set(ib))
    differ = [k for k in common if ia[k] != ib[k]]
    outcome = [k for k in differ if ia[k]["outcome"] != ib[k]["outcome"]]
    worst, where = 0.0, ""
    for k in differ:
        for c in METRIC_COLUMNS:
            d = _rel(ia[k][c], ib[k][c])
            if d > worst:
                worst, where = d, f"{c} of {' '.join(k)}"
    same_tables = _tables(got) == _tables(expected)
    extra = len(set(ia) - set(ib)), len(set(ib) - set(ia))
    return Reproduction(
        False,
        f"reproduction: {got} differs from {expected}: {len(differ) - len(outcome)} of "
        f"{len(common)} common episodes differ in metrics only, {len(outcome)} in outcome; "
        f"largest relative difference {worst:.3g}{f' ({where})' if where else ''}; "
        f"tables identical at printed precision: {'yes' if same_tables else 'no'}"
        + (
            f"; {extra[0]} episodes only in {got}, {extra[1]} only in {expected}"
            if any(extra)
            else ""
        ),
    )
