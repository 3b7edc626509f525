"""The decided runs of earlier sealed inputs: when the code, the weights or the protocol
change, the sealed seed changes with them, and the run in ``results/confirm`` can no
longer be resumed.  ``auvctl confirm`` then moves it aside, whole, to
``results/confirm/before/SEED/`` (its episodes, ``confirm.json``, verdicts and headline)
before the new seed's first episode, and the README blocks give every verdict and
headline figure of the new run beside the previous run's ("was ...").

Only the summaries of a moved run are committed (``results/confirm/.gitignore`` keeps its
episodes local: the commit that decided it holds them); ``history.jsonl`` stays where it
is and lists every run of every seed.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

BEFORE = "before"
#: the files ``auvctl confirm`` writes beside the episodes (``confirm_report.write_outputs``)
OUTPUTS = ("verdicts.md", "verdicts.csv", "secondary.csv", "headline.md")
#: what a decided (or interrupted) run consists of, moved together, in this order (the files
#: :func:`folder_seed` reads last)
RUN_FILES = (*OUTPUTS, "heldout", "nominal", "confirm.json")


def _json(path: Path) -> Any:
    """``path``'s JSON (a regular file, not a link), or one line saying what is wrong."""
    if path.is_symlink() or not path.is_file():
        raise UserError(f"{path}: not a regular file; move it away")
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: not readable JSON ({exc}); restore it or move it away") from None


def _seed(path: Path, key: str) -> int:
    data = _json(path)
    if not isinstance(data, dict) or type(data.get(key)) is not int:
        raise UserError(f"{path}: no integer {key!r}; not a confirm run's file: move it away")
    return data[key]


def folder_seed(out: Path) -> int | None:
    """The sealed base seed of the run in ``out`` (its nominal episodes', else its decided
    ``confirm.json``'s); None when ``out`` holds no run.  A link among the run's files, or
    a file that is not a run's, is one line."""
    for name in (*RUN_FILES, "nominal/run.json"):
        if (out / name).is_symlink():
            raise UserError(f"{out / name} is a link: a confirm run's files are its own; "
                            "replace it with the folder or file itself")  # fmt: skip
    for path, key in ((out / "nominal" / "run.json", "base_seed"), (out / "confirm.json", "seed")):
        if path.exists():
            return _seed(path, key)
    return None


def pending_move(out: Path) -> int | None:
    """The seed of a move into ``before/`` that was interrupted before it finished."""
    before = out / BEFORE
    if before.is_symlink() or (before.exists() and not before.is_dir()):
        raise UserError(f"{before} is not a folder: move it away")
    parts = sorted(before.glob(".*.partial"))
    if len(parts) > 1:
        raise UserError(f"{before} holds {len(parts)} unfinished moves: keep one")
    if parts and (parts[0].is_symlink() or not parts[0].is_dir()):
        raise UserError(f"{parts[0]} is not a folder: move it away")
    name = parts[0].name[1:].removesuffix(".partial") if parts else None
    if name is not None and not name.isdigit():
        raise UserError(f"{parts[0]}: not a move of auvctl confirm's; move it away")
    return None if name is None else int(name)


def move_aside(out: Path, seed: int, log: Callable[[str], None]) -> Path | None:
    """Move the run of other sealed inputs in ``out`` to ``out/before/ITS_SEED`` (returned);
    nothing to do (None) when ``out`` holds no run or this seed's.  Everything is checked
    before anything is written; the files go into a staging folder first, its seed files
    last, and the folder is renamed in one step, so an interrupted move is finished by the
    next run.  A decided run whose ``confirm.json`` lacks its headline or verdicts gets them
    written from its episodes and the history first, so the README can show them beside the
    new run's."""
    old, pending = folder_seed(out), pending_move(out)
    if old is None:
        old = pending
    if old is None or old == seed:
        return None
    if pending not in (None, old):
        raise UserError(
            f"{out} holds seed {old}'s run and an unfinished move of seed {pending}'s in "
            f"{out / BEFORE}: finish or undo that one by hand"
        )
    dest, part = out / BEFORE / str(old), out / BEFORE / f".{old}.partial"
    if dest.exists() or dest.is_symlink():
        raise UserError(f"{dest} exists already: move it or {out}'s run away by hand first")
    meta = _json(out / "confirm.json") if (out / "confirm.json").exists() else None
    if meta is not None and not (isinstance(meta, dict) and isinstance(meta.get("methods"), dict)):
        raise UserError(f"{out / 'confirm.json'}: not a decided run's; restore it or move it away")
    try:
        if meta is not None:
            _complete(out, old, meta)
        part.mkdir(parents=True, exist_ok=True)
        for name in RUN_FILES:  # the seed's files (nominal/, confirm.json) last
            if (out / name).exists():
                (out / name).rename(part / name)
        part.rename(dest)
    except OSError as exc:
        raise UserError(f"moving {out}'s run to {dest}: {exc}; rerun to finish the move") from None
    log(f"confirm: the sealed inputs changed since the run of seed {old} in {out}; its "
        f"episodes and verdicts moved to {dest} (the history keeps every run)")  # fmt: skip
    return dest


def _complete(out: Path, seed: int, meta: dict[str, Any]) -> None:
    """Write a decided run's headline and claim verdicts into its ``confirm.json`` where an
    older ``auvctl`` left them out (atomically: a move interrupted here starts again)."""
    import os

    from auvctl.evaluation.confirm import _rows, headline
    from auvctl.evaluation.confirm_report import history

    if "verdicts" in meta and ("headline" in meta or not (out / "nominal").is_dir()):
        return
    if "verdicts" not in meta:
        decided = [h for h in history(out) if h.get("seed") == seed and h.get("verdicts")
                   and not h.get("started") and not h.get("aborted")]  # fmt: skip
        if decided:
            meta["verdicts"] = decided[-1]["verdicts"]
    if "headline" not in meta and (out / "nominal" / "episodes.csv").is_file():
        plan = meta["methods"]
        names = [n for pols in plan.values() for n in pols]
        meta["headline"] = headline(plan, _rows(out / "nominal", names, meta.get("episodes", 0)))
    tmp = out / ".confirm.json.tmp"
    tmp.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, out / "confirm.json")


def _figure(x: Any) -> bool:
    return x is None or (isinstance(x, int | float) and not isinstance(x, bool))


def _checked(path: Path) -> dict[str, Any]:
    """A moved run's ``confirm.json``, checked for what the README blocks read from it."""
    r = _json(path)
    bad = "not a decided run's confirm.json"
    if (
        not isinstance(r, dict)
        or not isinstance(r.get("date"), str)
        or type(r.get("seed")) is not int
    ):
        raise UserError(f"{path}: {bad} (date, seed); restore it (git checkout) or delete it")
    for key in ("code_fingerprint", "weights_digest"):
        if not isinstance(r.get(key), str):
            raise UserError(f"{path}: {bad} ({key}); restore it (git checkout) or delete it")
    for key in ("verdicts", "exploratory"):
        v = r.get(key, {})
        if not isinstance(v, dict) or not all(isinstance(w, str) for w in v.values()):
            raise UserError(f"{path}: {bad} ({key}); restore it (git checkout) or delete it")
    head = r.get("headline", [])
    fig = ("avoid_pct", "avoid_min", "avoid_max", "rud_deg")
    if not isinstance(head, list) or not all(
        isinstance(h, dict) and isinstance(h.get("method"), str)
        and isinstance(h.get("scenario"), str) and all(_figure(h.get(k)) for k in fig)
        for h in head
    ):  # fmt: skip
        raise UserError(f"{path}: {bad} (headline); restore it (git checkout) or delete it")
    return r


def previous_run(out: Path) -> dict[str, Any] | None:
    """The latest decided run moved aside in ``out/before`` (its ``confirm.json``: seed,
    digests, date, headline, verdicts and exploratory verdicts, each checked), or None."""
    pending_move(out)  # before/ itself checked
    runs = [_checked(p) for p in sorted((out / BEFORE).glob("*/confirm.json"))
            if not p.parent.name.startswith(".")]  # fmt: skip
    return max(runs, key=lambda r: r["date"]) if runs else None
