"""``auvctl confirm`` (``make confirm``): the confirmatory protocol, run once on sealed
episodes, into ``results/confirm/``.

1. The protocol (:mod:`auvctl.evaluation.protocol`) is read and checked; the sealed base
   seed is derived from the episode code, every shipped tensor and the protocol file.
2. Every training seed's policy of every seeded method, and each method without seeds,
   plays ``episodes.nominal`` sealed episodes per scenario (``nominal/``: ``compare``
   seeds from the sealed base, which no command line reaches); the held-out
   methods' seeds play ``episodes.heldout`` per scenario under every other held-out
   condition, each condition on its own derived seed (``heldout/CONDITION/``).  Both are
   ``auvctl compare`` folders: resumable (rerun ``make confirm``), with progress.
3. The hypotheses are decided (:mod:`auvctl.evaluation.confirm_stats`): ``verdicts.md``
   and ``verdicts.csv`` (estimate, interval, raw and Holm-adjusted p, power at the margin,
   the verdict, what would decide an inconclusive one), the secondary per-episode tests of
   the shipped policies, ``confirm.json`` (the sealed inputs), and one line appended to
   ``history.jsonl`` (date, commit, digests, seed, every verdict): repeated looks show.

``--plan PILOT`` instead reads a development-seed compare folder (``auvctl compare --seed
777 --methods seeds,rmpc,apf,...``) and writes the power analysis that chose the episode
counts (``evaluation/protocol_power.csv``); it never touches the sealed episodes.
"""

from __future__ import annotations

import argparse
import datetime as dt
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.evaluation.protocol import Protocol


def policies(method: str, models: Path) -> list[str]:
    """Registry names of ``method``'s training-seed policies (``hdao-seed3+shield``)."""
    from auvctl.evaluation.registry import SHIELD_SUFFIX as SHIELD

    base = method.removesuffix(SHIELD)
    suffix = SHIELD if method.endswith(SHIELD) else ""
    seeds = sorted(int(p.name[4:]) for p in (models / base / "seeds").glob("seed*")
                   if p.name[4:].isdigit() and (p / "policy.safetensors").exists())  # fmt: skip
    return [f"{base}-seed{s}{suffix}" for s in seeds]


def plan_methods(p: Protocol, models: Path) -> dict[str, list[str]]:
    """Method -> the policies it enters with (refused below the protocol's seed count)."""
    from auvctl.evaluation.registry import SHIELD_SUFFIX as SHIELD

    out: dict[str, list[str]] = {}
    for m in p.seeded:
        pols = policies(m, models)
        if len(pols) < p.min_seeds:
            raise UserError(
                f"{m} has {len(pols)} training seeds in {models}; the protocol needs "
                f"{p.min_seeds} (auvctl train {m.removesuffix(SHIELD)} --seeds 0-4, then ship)"
            )
        out[m] = pols
    for m in p.fixed:
        out[m] = [m]
    return out


def _shipped(p: Protocol) -> list[str]:
    """The shipped policies of the seeded methods (the secondary tests)."""
    return list(p.seeded)


def _run_files(out: Path, name: str) -> list[Path]:
    """``name`` in this run's episode folders (``nominal/``, ``heldout/*/``; never the runs
    of earlier sealed inputs moved to ``before/``)."""
    return sorted([*(out / "nominal").glob(name), *(out / "heldout").glob(f"*/{name}")])


def _played(out: Path) -> int:
    """Sealed episodes already in ``out`` (rows of every episodes.csv), which a run resumes."""
    n = 0
    for f in _run_files(out, "episodes.csv"):
        with f.open() as fh:
            n += max(0, sum(1 for line in fh if line.strip()) - 1)
    return n


def episode_hours(out: Path) -> float:
    """CPU-hours of the sealed episodes in ``out``: the sum of their wall times
    (``timing.csv``; every run that played some of them counts), the protocol's cost."""
    import csv

    total = 0.0
    for f in _run_files(out, "timing.csv"):
        with f.open(newline="") as fh:
            total += sum(float(r["episode_wall_s"] or 0.0) for r in csv.DictReader(fh))
    return total / 3600.0


def run_episodes(
    p: Protocol, seed: int, out: Path, models: Path, workers: int, progress: bool,
    log: Callable[[str], None],
) -> None:  # fmt: skip
    """Play (or resume) every sealed episode of the protocol into ``out``."""
    from auvctl.evaluation.compare import CompareSettings, run_compare
    from auvctl.evaluation.conditions import condition_overrides
    from auvctl.evaluation.protocol import condition_seed
    from auvctl.world.scenarios import SCENARIOS

    plan = plan_methods(p, models)
    names = [n for m in plan.values() for n in m] + _shipped(p)
    log(f"confirm: {len(names)} policies x {p.episodes} episodes per scenario (nominal)")
    run_compare(
        CompareSettings(
            scenarios=list(SCENARIOS), methods=list(dict.fromkeys(names)), runs=p.episodes,
            seed=seed, out=out / "nominal", workers=workers, trajectory_runs=0,
            progress=progress,
        ),
        log,
    )  # fmt: skip
    held = [n for m in p.heldout_methods for n in plan[m]]
    for c in p.conditions:
        if c == "nominal":
            continue
        log(f"confirm: held-out {c}: {len(held)} policies x {p.heldout_episodes} episodes")
        run_compare(
            CompareSettings(
                scenarios=list(SCENARIOS), methods=held, runs=p.heldout_episodes,
                seed=condition_seed(seed, c), out=out / "heldout" / c, workers=workers,
                trajectory_runs=0, progress=progress,
                scenario_overrides=condition_overrides(c), condition=c,
            ),
            log,
        )  # fmt: skip


def _rows(folder: Path, names: list[str], runs: int) -> list[dict[str, Any]]:
    """The episodes of ``folder``, refused unless every policy has all its runs."""
    from auvctl.evaluation.report import load_episodes

    rows = load_episodes(folder)
    count: dict[str, int] = {}
    for r in rows:
        count[r["method"]] = count.get(r["method"], 0) + 1
    short = [n for n in names if count.get(n, 0) < 3 * runs]
    if short:
        raise UserError(
            f"{folder}: {', '.join(short[:3])} lack episodes ({count.get(short[0], 0)} of "
            f"{3 * runs}); a method was unavailable (the lines above say why): fix it and "
            "rerun make confirm to resume"
        )
    return rows


def decide(
    p: Protocol, plan: dict[str, list[str]], rows_of: Callable[[str], list[dict[str, Any]]]
) -> list[Any]:
    """Every comparison of every hypothesis, Holm-adjusted, with its verdict."""
    import dataclasses
    from collections import Counter

    from auvctl.evaluation import confirm_stats as cs

    comps = []
    for h in p.hypotheses:
        for cond in h.conditions:
            rows = rows_of(cond)
            a = cs.scores(rows, plan[h.a], h.scenarios, h.metric, h.a in p.seeded)
            for b_name in h.b or (None,):
                b = (cs.scores(rows, plan[b_name], h.scenarios, h.metric, b_name in p.seeded)
                     if b_name else None)  # fmt: skip
                margin = p.margins[h.metric]
                try:
                    r = cs.compare(a, b, h.value, h.kind, h.metric, margin, p.alpha)
                except ValueError:  # too few successful episodes for a rudder or time mean
                    r = {"delta": float("nan"), "se": float("nan"), "df": float("nan"),
                         "ci": (float("nan"), float("nan")), "p_support": 1.0,
                         "p_refute": 1.0, "power": float("nan")}  # fmt: skip
                comps.append(cs.Comparison(
                    hypothesis=h.id, family=h.family, kind=h.kind, metric=h.metric, a=h.a,
                    b=b_name or f"{h.value:g}", condition=cond, margin=margin,
                    seeds_a=a.pooled.size, seeds_b=b.pooled.size if b else 0,
                    per_scenario=cs.per_scenario(a, b, h.value, h.metric, h.scenarios, p.alpha),
                    **r,
                ))  # fmt: skip
    comps = cs.adjust(comps, p.alpha)
    family_size = Counter(c.family for c in comps)
    out = []
    for c in comps:
        if c.verdict == "inconclusive" and c.se != c.se:
            c = dataclasses.replace(c, decide="undefined: too few successful episodes")
        elif c.verdict == "inconclusive":
            h = next(x for x in p.hypotheses if x.id == c.hypothesis)
            rows = rows_of(c.condition)
            a = cs.scores(rows, plan[h.a], h.scenarios, h.metric, h.a in p.seeded)
            b = (cs.scores(rows, plan[c.b], h.scenarios, h.metric, c.b in p.seeded)
                 if h.b else None)  # fmt: skip
            need = cs.what_decides(a, b, c.delta, c.margin, p.alpha, p.power_target,
                                   kind=c.kind, family_size=family_size[c.family])  # fmt: skip
            c = dataclasses.replace(c, decide=need)
        out.append(c)
    return out


def secondary(p: Protocol, rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The shipped policies' paired per-episode tests (nominal episodes), Holm within the
    same families; labelled secondary wherever shown."""
    import numpy as np

    from auvctl.evaluation import confirm_stats as cs

    by = {(r["method"], r["scenario"], int(r["run"])): r for r in rows}
    out = []
    for h in p.hypotheses:
        if h.conditions != ("nominal",) or h.kind == "at-least":
            continue
        for b in h.b:
            d = []
            for (m, s, i), ra in by.items():
                rb = by.get((b, s, i))
                if m != h.a or s not in h.scenarios or rb is None:
                    continue
                if h.metric == "success":
                    d.append(float(bool(ra["success"])) - float(bool(rb["success"])))
                elif ra["success"] and rb["success"]:
                    d.append(float(rb[h.metric]) - float(ra[h.metric]))
            mean, ps, pr = cs.paired_test(np.array(d), h.kind, p.margins[h.metric])
            out.append({"hypothesis": h.id, "family": h.family, "a": h.a, "b": b,
                        "metric": h.metric, "pairs": len(d), "mean": mean,
                        "p_support": ps, "p_refute": pr})  # fmt: skip
    for fam in dict.fromkeys(r["family"] for r in out):
        idx = [i for i, r in enumerate(out) if r["family"] == fam]
        sup = cs.holm([out[i]["p_support"] for i in idx], p.alpha)
        ref = cs.holm([out[i]["p_refute"] for i in idx], p.alpha)
        for i, s_, r_ in zip(idx, sup, ref, strict=True):
            out[i].update(p_support_adj=s_, p_refute_adj=r_, verdict="supported" if s_ < p.alpha
                          else "refuted" if r_ < p.alpha else "inconclusive")  # fmt: skip
    return out


def headline(plan: dict[str, list[str]], rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every method x scenario on the sealed episodes: Avoid % and mean rudder (deg) over
    successful episodes, as the mean over the method's policies (its training seeds), with
    the lowest and highest seed; the rudder is None where no policy succeeded."""
    import numpy as np

    from auvctl.evaluation.protocol import SCENARIOS

    out = []
    for m, pols in plan.items():
        for s in SCENARIOS:
            avoid, rud = [], []
            for pol in pols:
                rs = [r for r in rows if r["method"] == pol and r["scenario"] == s]
                ok = [r["rud_tv_deg"] for r in rs if r["success"]]
                avoid.append(100.0 * len(ok) / max(len(rs), 1))
                rud += [float(np.mean(ok))] if ok else []
            out.append({"method": m, "scenario": s, "policies": len(pols),
                        "avoid_pct": float(np.mean(avoid)), "avoid_min": min(avoid),
                        "avoid_max": max(avoid),
                        "rud_deg": float(np.mean(rud)) if rud else None})  # fmt: skip
    return out


def _move_aside(out: Path, inputs: dict[str, Any], committed_protocol: bool,
                new_run: bool) -> str | None:  # fmt: skip
    """A run of other sealed inputs in ``out`` (the weights, code or protocol changed) is
    moved to ``out/before/`` when ``new_run`` says so, so that the new seed starts anew and
    the README can show both; without it the run is refused (a new run plays every sealed
    episode again: hours, and a look that the history keeps). A draft protocol never moves
    the committed run: it takes its own ``--out``."""
    from auvctl.evaluation.confirm_archive import folder_seed, move_aside, pending_move

    seed = inputs["seed"]
    old = folder_seed(out)
    old = pending_move(out) if old is None else old
    if old is None or old == seed:
        return None
    if not committed_protocol:
        raise UserError(f"{out} holds a run of other sealed inputs (seed {old}), which a draft "
                        "protocol never moves aside: give the draft its own --out")  # fmt: skip
    if not new_run:
        changed = _changed(out, inputs)
        raise UserError(
            f"{out} holds the run of seed {old}, and the {changed} changed since, which seals "
            "new episodes: rerun with --new-run (make confirm NEW=1) to move that run aside "
            "and play them (hours)"
        )
    dest = move_aside(out, seed, print)
    return None if dest is None else dest.relative_to(out).as_posix()


def _changed(out: Path, inputs: dict[str, Any]) -> str:
    """Which sealed inputs differ from those of ``out``'s decided run ("weights and code")."""
    import json

    try:
        made = json.loads((out / "confirm.json").read_text())
    except (OSError, ValueError):
        return "sealed inputs"
    if not isinstance(made, dict):
        return "sealed inputs"
    names = {"weights_digest": "weights", "code_fingerprint": "code",
             "protocol_digest": "protocol"}  # fmt: skip
    diff = [word for key, word in names.items() if made.get(key) != inputs.get(key)]
    return " and ".join([", ".join(diff[:-1]), diff[-1]] if len(diff) > 1 else diff) or (
        "sealed inputs"
    )


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("--out", default="results/confirm", help="folder (results/confirm)")
    sp.add_argument("--models", default=None, help="the models folder (default: the shipped)")
    sp.add_argument("--workers", type=int, default=0, help="worker processes (default: cores)")
    sp.add_argument("--no-progress", action="store_true", help="plain lines, no progress bar")
    sp.add_argument(
        "--protocol",
        default=None,
        metavar="FILE",
        help="a draft protocol (its own digest gives it its own sealed episodes; the "
        "committed verdicts use evaluation/protocol.toml)",
    )
    sp.add_argument(
        "--readme",
        action="append",
        default=[],
        metavar="FILE",
        help="also rewrite FILE's confirm block (the verdicts) between its markers; repeatable",
    )
    sp.add_argument(
        "--why",
        default="",
        metavar="TEXT",
        help="one line on why this run is made, kept in its history lines (for example a "
        "rerun that only re-renders decided episodes)",
    )
    sp.add_argument(
        "--new-run",
        action="store_true",
        help="start a run on new sealed inputs (other weights, code or protocol than the "
        "run in --out was decided on): that run is moved aside to --out/before/SEED and new "
        "sealed episodes are played (hours); without it such a run is refused",
    )
    sp.add_argument(
        "--plan",
        metavar="PILOT",
        default=None,
        help="write the power analysis from a development-seed compare folder",
    )
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.evaluation.blocks import read_targets, write_targets
    from auvctl.evaluation.confirm_archive import previous_run
    from auvctl.evaluation.confirm_report import (
        append_history,
        claim_rows,
        exploratory_verdicts,
        readme_headline_markdown,
        readme_markdown,
        record_start,
        verdict_summary,
        write_outputs,
    )
    from auvctl.evaluation.protocol import PROTOCOL_FILE, load_protocol, sealed_inputs
    from auvctl.evaluation.reproducibility import platform_line
    from auvctl.training.models import models_dir

    models = Path(args.models) if args.models else models_dir()
    path = Path(args.protocol) if args.protocol else PROTOCOL_FILE
    if not path.is_file():
        raise UserError(f"--protocol {path}: no such file")
    try:
        p = load_protocol(path)
    except (ValueError, KeyError, TypeError) as exc:
        raise UserError(f"{path}: {exc}") from None
    if args.workers < 0:
        raise UserError("--workers must be 0 (one per core) or more")
    if args.plan is not None and args.readme:
        raise UserError("--readme goes with a confirmatory run, not with --plan")
    if any(ch in args.why for ch in "|`\r\n") or len(args.why) > 300:
        raise UserError("--why: one line of at most 300 characters, without '|' or '`'")
    if args.why and args.plan is not None:
        raise UserError("--why goes with a confirmatory run, not with --plan")
    texts = read_targets(args.readme, ("confirm", "confirm-headline"))  # before any episode
    if args.plan is not None:
        from auvctl.evaluation.confirm_plan import write_plan

        write_plan(p, [Path(f) for f in args.plan.split(",") if f.strip()], models)
        return 0
    inputs = sealed_inputs(models, path)
    out = Path(args.out)
    plan_methods(p, models)  # every policy there, before anything is moved or played
    moved = _move_aside(out, inputs, path.resolve() == PROTOCOL_FILE.resolve(), args.new_run)
    prev = previous_run(out)  # checked before any sealed episode, used by the README blocks
    t0 = time.time()
    now = dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    record_start({**inputs, "out": out, "date": now, "episodes": p.episodes, "why": args.why,
                  "moved_aside": moved}, _played(out))  # fmt: skip
    run_episodes(p, inputs["seed"], out, models, args.workers, not args.no_progress, print)
    plan = plan_methods(p, models)
    names = [n for v in plan.values() for n in v] + _shipped(p)
    held = [n for m in p.heldout_methods for n in plan[m]]
    rows = {"nominal": _rows(out / "nominal", names, p.episodes)}
    for c in p.conditions:
        if c != "nominal":
            rows[c] = _rows(out / "heldout" / c, held, p.heldout_episodes)
    comps = decide(p, plan, rows.__getitem__)
    sec = secondary(p, rows["nominal"])
    meta = {**inputs, "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "episodes": p.episodes, "heldout_episodes": p.heldout_episodes,
            "wall_s": round(time.time() - t0, 1), "methods": plan,
            "episode_cpu_s": round(3600 * episode_hours(out), 1),
            "platform": platform_line(), "why": args.why}  # fmt: skip
    append_history(out, p, comps, meta)
    head = headline(plan, rows["nominal"])
    meta |= {"headline": head, "verdicts": {h.id: w for h, w, _ in claim_rows(p, comps)},
             "exploratory": exploratory_verdicts(out.parent)}  # fmt: skip
    write_outputs(out, p, comps, sec, meta, head, prev)
    blocks = {"confirm": readme_markdown(p, comps, meta, out, prev),
              "confirm-headline": readme_headline_markdown(
                  head, meta, out, prev, verdict_summary(p, comps))}  # fmt: skip
    write_targets(texts, blocks, "confirm")
    print(f"confirm: verdicts in {out}/verdicts.md; history {out}/history.jsonl")
    return 0
