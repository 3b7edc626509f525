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
#: what a decided (or interrupted) run consists of, moved together, in this order (the files
#: :func:`folder_seed` reads last)
RUN_FILES = ("verdicts.md", "verdicts.csv", "secondary.csv", "headline.md", "heldout",
             "nominal", "confirm.json")  # fmt: skip


def folder_seed(out: Path) -> int | None:
    """The sealed base seed of the run in ``out`` (its nominal episodes', else its decided
    ``confirm.json``'s); None when ``out`` holds no run."""
    for path, key in ((out / "nominal" / "run.json", "base_seed"), (out / "confirm.json", "seed")):
        if path.is_file() and not path.is_symlink():
            try:
                return int(json.loads(path.read_text())[key])
            except (ValueError, KeyError, TypeError) as exc:
                raise UserError(f"{path}: not a confirm run's file ({exc}); move it away") from None
    return None


def pending_move(out: Path) -> int | None:
    """The seed of a move into ``before/`` that was interrupted before it finished."""
    parts = sorted((out / BEFORE).glob(".*.partial"))
    if len(parts) > 1:
        raise UserError(f"{out / BEFORE} holds {len(parts)} unfinished moves: keep one")
    try:
        return int(parts[0].name[1:].split(".")[0]) if parts else None
    except ValueError:
        raise UserError(f"{parts[0]}: not a move of auvctl confirm's; move it away") from None


def move_aside(out: Path, seed: int, log: Callable[[str], None]) -> Path | None:
    """Move the run of other sealed inputs in ``out`` to ``out/before/ITS_SEED`` (returned);
    nothing to do (None) when ``out`` holds no run or this seed's.  The files go into a
    staging folder first, its seed files last, and the folder is renamed in one step, so an
    interrupted move is finished by the next run.  A decided run whose ``confirm.json``
    lacks its headline or verdicts gets them written from its episodes and the history
    first, so the README can show them beside the new run's."""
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
    if dest.exists():
        raise UserError(f"{dest} exists already: move it or {out}'s run away by hand first")
    _complete(out, old)
    part.mkdir(parents=True, exist_ok=True)
    for name in RUN_FILES:  # the seed's files (nominal/, confirm.json) last
        if (out / name).exists() or (out / name).is_symlink():
            (out / name).rename(part / name)
    part.rename(dest)
    log(f"confirm: the sealed inputs changed since the run of seed {old} in {out}; its "
        f"episodes and verdicts moved to {dest} (the history keeps every run)")  # fmt: skip
    return dest


def _complete(out: Path, seed: int) -> None:
    """Write a decided run's headline and claim verdicts into its ``confirm.json`` where an
    older ``auvctl`` left them out (atomically: a move interrupted here starts again)."""
    import os

    from auvctl.evaluation.confirm import _rows, headline
    from auvctl.evaluation.confirm_report import history

    path = out / "confirm.json"
    if not path.is_file() or path.is_symlink():
        return
    meta = json.loads(path.read_text())
    if "verdicts" not in meta:
        decided = [h for h in history(out) if h.get("seed") == seed and h.get("verdicts")
                   and not h.get("started") and not h.get("aborted")]  # fmt: skip
        if decided:
            meta["verdicts"] = decided[-1]["verdicts"]
    if "headline" not in meta and (out / "nominal" / "episodes.csv").is_file():
        plan = meta["methods"]
        names = [n for pols in plan.values() for n in pols]
        meta["headline"] = headline(plan, _rows(out / "nominal", names, meta["episodes"]))
    tmp = path.with_name(".confirm.json.tmp")
    tmp.write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    os.replace(tmp, path)


def previous_run(out: Path) -> dict[str, Any] | None:
    """The latest decided run moved aside in ``out/before`` (its ``confirm.json``: seed,
    digests, date, headline, verdicts and exploratory verdicts), or None."""
    runs = []
    for path in sorted((out / BEFORE).glob("*/confirm.json")):
        if path.is_symlink():
            continue
        try:
            runs.append(json.loads(path.read_text()))
        except ValueError:
            raise UserError(f"{path} is damaged: restore it (git checkout) or delete it") from None
    runs = [r for r in runs if isinstance(r, dict) and "date" in r]
    return max(runs, key=lambda r: r["date"]) if runs else None
