"""``episodes.csv`` and ``timing.csv``: columns, durable appends, verified reads.

Each episode row ends with ``row_sha256``, the first 16 hex digits of the SHA-256 of the
row's other fields as written.  Reading (by ``compare`` on resume and by ``report``)
drops, with one line each: a torn last line (a killed run), a row whose checksum does not
match (edited or corrupted), a second row for the same (method, scenario, run), and a
run outside the comparison's range.  ``compare`` then runs the dropped episodes again.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.evaluation.metrics import METRIC_COLUMNS

EPISODE_COLUMNS = (
    "method",
    "scenario",
    "run",
    "seed",
    "outcome",
    "reason",
    "success",
    *METRIC_COLUMNS,
    "controller_stats",
    "config_hash",
    "row_sha256",
)
TIMING_COLUMNS = (
    "method",
    "scenario",
    "run",
    "steps",
    "act_median_us",
    "act_p99_us",
    "env_step_mean_us",
    "episode_wall_s",
    "harness_overhead",
)
KEY = ("method", "scenario", "run")


def fmt(v: Any) -> str:
    """A value as written: floats by ``repr`` (round-trip exact), NaN as ``nan``."""
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def row_checksum(fields: list[str]) -> str:
    """Checksum of a row's fields (every column before ``row_sha256``), as written."""
    return hashlib.sha256("\x1f".join(fields).encode()).hexdigest()[:16]


def _cells(row: dict[str, Any], columns: tuple[str, ...]) -> list[str]:
    cells = [fmt(row[c]) for c in columns if c != "row_sha256"]
    if columns[-1] == "row_sha256":
        cells.append(row_checksum(cells))
    return cells


def read_rows(
    path: Path,
    columns: tuple[str, ...],
    runs: int | None = None,
    warn: Callable[[str], None] | None = None,
) -> list[dict[str, str]]:
    """The verified rows of a file written by this module (see the module docstring);
    ``runs``: episodes per (method, scenario) of the comparison, for the range check."""
    if not path.exists():
        return []
    lines = path.read_text().splitlines(keepends=True)
    say = warn or (lambda m: None)
    if lines and not lines[-1].endswith("\n"):
        say(f"{path}: dropped an incomplete last line (a run was interrupted)")
        lines = lines[:-1]
    if not lines:
        return []
    reader = csv.reader(io.StringIO("".join(lines)))
    if tuple(next(reader)) != columns:
        raise UserError(
            f"{path} was not written by this auvctl version (columns differ); use another --out"
        )
    out: list[dict[str, str]] = []
    seen: dict[tuple[str, ...], int] = {}
    checked = columns[-1] == "row_sha256"
    for n, cells in enumerate(reader, start=2):
        where = f"{path} line {n}"
        if len(cells) != len(columns):
            say(f"{where}: {len(cells)} fields, expected {len(columns)}; dropped")
            continue
        if checked and row_checksum(cells[:-1]) != cells[-1]:
            say(f"{where}: checksum does not match (edited or corrupted); dropped")
            continue
        row = dict(zip(columns, cells, strict=True))
        key = tuple(row[k] for k in KEY)
        if key in seen:
            say(f"{where}: a second row for {' '.join(key)} (first on line {seen[key]}); dropped")
            continue
        if not row["run"].isdigit() or (runs is not None and int(row["run"]) >= runs):
            say(f"{where}: run {row['run']} is outside this comparison's 0..{runs}; dropped")
            continue
        seen[key] = n
        out.append(row)
    return out


def write_rows(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    """Write the whole file atomically (temporary file, fsync, rename)."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for r in rows:
            w.writerow(_cells(r, columns))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def write_text_atomic(path: Path, text: str) -> None:
    """``path.write_text(text)``, but a reader never sees half a file."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w") as fh:
        fh.write(text)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


class Appender:
    """Appends rows durably (flush + fsync per row), each with its checksum."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.columns = columns
        new = not path.exists()
        self.fh = path.open("a", newline="")
        self.w = csv.writer(self.fh, lineterminator="\n")
        if new:
            self.w.writerow(columns)

    def add(self, row: dict[str, Any]) -> None:
        self.w.writerow(_cells(row, self.columns))
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()
