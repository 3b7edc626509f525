"""``episodes.csv`` and ``timing.csv``: columns, durable appends, verified reads.

Each episode row ends with ``row_sha256``, the first 16 hex digits of the SHA-256 of the
row's other fields as written.  Reading (by ``compare`` on resume and by ``report``)
drops, with one line each: a torn last line (a killed run), a row whose checksum does not
match (edited or corrupted), a second row for the same (method, scenario, run), and a
run outside the comparison's range.  ``compare`` then runs the dropped episodes again.
"""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import json
import math
import os
import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.evaluation.metrics import METRIC_COLUMNS
from auvctl.safeio import MIB, open_nofollow, read_text_capped

#: the largest episodes.csv or timing.csv read (bytes); 100 runs x 3 scenarios x 20
#: methods is about 3 MiB
EPISODES_CAP = 512 * MIB
RUN_JSON_CAP = 16 * MIB  # bytes: the largest run.json read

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
    lines = read_text_capped(path, EPISODES_CAP, "episodes").splitlines(keepends=True)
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
        run = row["run"]
        if not (run.isascii() and run.isdigit()) or (runs is not None and int(run) >= runs):
            say(f"{where}: run {run} is outside this comparison's 0..{runs}; dropped")
            continue
        key = (row["method"], row["scenario"], str(int(run)))  # "01" is run 1
        if key in seen:
            say(f"{where}: a second row for {' '.join(key)} (first on line {seen[key]}); dropped")
            continue
        row["run"] = key[2]
        seen[key] = n
        out.append(row)
    return out


def write_rows(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    """Write the whole file atomically (temporary file, fsync, rename)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow(_cells(r, columns))
    write_text_atomic(path, buf.getvalue())


def write_text_atomic(path: Path, text: str) -> None:
    """``path.write_text(text)``, but a reader never sees half a file: a temporary file
    (never through a link), fsync, rename.  A failure (a full disk) leaves ``path`` as it
    was and no temporary file, and is a UserError naming it."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with contextlib.suppress(FileNotFoundError):
        if tmp.is_symlink():
            tmp.unlink()
    fd = open_nofollow(tmp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
    try:
        with os.fdopen(fd, "w", newline="") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise UserError(
            f"cannot write {path} ({exc.strerror or exc}); it is unchanged: free space or "
            "fix the folder, then rerun the same command"
        ) from None


class Appender:
    """Appends rows durably (flush + fsync per row), each with its checksum."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.columns = columns
        new = not path.exists()
        fd = open_nofollow(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT)
        self.fh = os.fdopen(fd, "a", newline="")
        self.w = csv.writer(self.fh, lineterminator="\n")
        if new:
            self.w.writerow(columns)

    def add(self, row: dict[str, Any]) -> None:
        self.w.writerow(_cells(row, self.columns))
        self.fh.flush()
        os.fsync(self.fh.fileno())

    def close(self) -> None:
        self.fh.close()


#: what a method name may be: it names folders and CSV and TeX cells, so nothing a
#: spreadsheet, shell or path could read as more than a name
METHOD_NAME = re.compile(r"[a-z0-9][a-z0-9_.+-]*")
METHOD_NAME_TEXT = "lower-case letters, digits and _ . + - (starting with a letter or digit)"


def check_method_name(name: str) -> str:
    """``name`` when it matches :data:`METHOD_NAME` (at most 100 characters), else a
    UserError naming it."""
    if not isinstance(name, str) or len(name) > 100 or not METHOD_NAME.fullmatch(name):
        raise UserError(f"method name {name!r} is not allowed; use {METHOD_NAME_TEXT}")
    return name


def check_against_run(rows: list[dict[str, Any]], meta: dict[str, Any], where: str) -> None:
    """UserError naming the first row that contradicts ``run.json`` (``meta``): a method
    name outside :data:`METHOD_NAME` or not among its methods, a scenario it did not run,
    a seed that is not ``episode_seed("compare", base_seed, scenario, run)``, or a
    ``config_hash`` other than the one recorded for its method and scenario (or, where
    none is recorded, other than the first row's of that method and scenario)."""
    from auvctl.seeds import episode_seed

    methods, scenarios = meta.get("methods"), meta.get("scenarios")
    base, hashes = meta.get("base_seed"), meta.get("config_hashes") or {}
    first: dict[tuple[str, str], str] = {}
    for r in rows:
        m, sc, run = r["method"], r["scenario"], int(r["run"])
        what = f"{where}: the row of {m!r} {sc!r} run {run}"
        check_method_name(m)
        if isinstance(methods, list) and m not in methods:
            raise UserError(f"{what} is of a method its run.json does not list; remove it")
        if isinstance(scenarios, dict) and sc not in scenarios:
            raise UserError(f"{what} is of a scenario its run.json does not list; remove it")
        if isinstance(base, int) and str(r["seed"]) != str(episode_seed("compare", base, sc, run)):
            raise UserError(
                f"{what} has seed {r['seed']}, not run {run}'s of base seed {base} (a row of "
                "another run or relabelled); remove it"
            )
        want = (hashes.get(m) or {}).get(sc) or first.setdefault((m, sc), r["config_hash"])
        if r["config_hash"] != want:
            raise UserError(
                f"{what} was made with other options, weights or code (config_hash "
                f"{r['config_hash']}, expected {want}); remove it, or use another folder"
            )


def read_run_json(path: Path) -> dict[str, Any]:
    """``run.json`` as written by compare: a regular file of at most RUN_JSON_CAP bytes
    holding a JSON object (UserError otherwise)."""
    try:
        meta = json.loads(read_text_capped(path, RUN_JSON_CAP, "run description"))
    except (ValueError, RecursionError):
        meta = None
    if not isinstance(meta, dict):
        raise UserError(f"{path} is not a run description written by compare")
    return meta
