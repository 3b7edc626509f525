"""``auvctl compare`` and ``auvctl report``: argument set-up and run functions."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from pathlib import Path

from auvctl.errors import UserError


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number 0 or more, got {v}")
    return v


def register_compare(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument(
        "--scenarios",
        default="all",
        help="comma-separated: static,low-speed,high-speed, or all (default)",
    )
    sp.add_argument("--runs", type=_positive_int, default=100, help="episodes per scenario")
    sp.add_argument(
        "--methods",
        default="all",
        help="comma-separated method names, or all; METHOD-seedS runs a learned method's "
        "training seed S, and seeds runs every shipped seed of every learned method",
    )
    sp.add_argument("--seed", type=_positive_int, default=2026, help="base seed (default 2026)")
    sp.add_argument("--out", default="runs/latest", help="output folder (default runs/latest)")
    sp.add_argument(
        "--workers", type=_positive_int, default=0, help="worker processes (default: one per core)"
    )
    sp.add_argument("--executor", default="process", help="process (default) or ray")
    sp.add_argument(
        "--resume",
        action="store_true",
        help="require an existing run in --out (resuming is automatic anyway)",
    )
    sp.add_argument(
        "--trajectories",
        type=_positive_int,
        default=3,
        help="runs per method and scenario whose trajectories are saved (default 3)",
    )
    sp.add_argument("--no-progress", action="store_true", help="no progress output")
    sp.add_argument(
        "--expect",
        metavar="CSV",
        help="at the end, say whether --out's episodes.csv reproduces CSV byte for byte, and "
        "if not exactly how not (make compare: results/episodes.csv)",
    )
    sp.add_argument(
        "--strict",
        action="store_true",
        help="with --expect: exit 1 unless episodes.csv reproduces CSV byte for byte",
    )
    sp.add_argument(
        "--condition",
        default="nominal",
        help="held-out world changes applied to every scenario: nominal (default), "
        "strong-current, more-obstacles, cmems-scs, or several joined by commas "
        "(docs/evaluation.md)",
    )
    return run_compare_cli


def run_compare_cli(args: argparse.Namespace) -> int:
    from auvctl.evaluation.compare import CompareSettings, parse_list, run_compare
    from auvctl.evaluation.conditions import combine
    from auvctl.evaluation.registry import available_methods, seed_methods
    from auvctl.world.scenarios import SCENARIOS

    if args.strict and not args.expect:
        raise UserError("--strict needs --expect CSV (the file to reproduce)")
    if args.runs < 1:
        raise UserError("--runs must be at least 1")
    try:
        condition, overrides = combine(args.condition)
    except ValueError as exc:
        raise UserError(f"--condition: {exc}") from None
    s = CompareSettings(
        scenarios=parse_list(args.scenarios, SCENARIOS, "scenarios"),
        methods=_methods(args.methods, list(available_methods()), seed_methods()),
        runs=args.runs,
        seed=args.seed,
        out=Path(args.out),
        workers=args.workers,
        executor=args.executor,
        resume=args.resume,
        trajectory_runs=args.trajectories,
        progress=not args.no_progress,
        scenario_overrides=overrides or None,
        condition=condition,
    )
    res = run_compare(s, log=lambda m: sys.stderr.write(m + "\n"))
    if not res["episodes_total"]:
        raise UserError("no method could run (see the lines above)")
    print(
        f"compare: {res['episodes_run']} episodes run, {res['episodes_total']} in "
        f"{s.out}/episodes.csv, {res['wall_s']:.1f} s with {res['workers']} workers; "
        f"report in {s.out}/report.md"
    )
    if args.expect:
        from auvctl.evaluation.reproducibility import compare_episode_files, platform_line

        rep = compare_episode_files(s.out / "episodes.csv", Path(args.expect))
        print(rep.text)
        print(platform_line())
        if args.strict and not rep.identical:
            return 1
    return 0


def _methods(text: str, known: list[str], seeded: list[str]) -> list[str]:
    """``--methods``: ``all`` (every method), ``seeds`` (every shipped training seed of the
    learned methods) or names, ``METHOD-seedS`` among them."""
    from auvctl.evaluation.compare import parse_list

    if text.strip() == "seeds":
        if not seeded:
            raise UserError("--methods seeds: no seed policies in models/*/seeds (auvctl ship)")
        return seeded
    if text.strip() == "all":
        return known
    return parse_list(text, known + seeded, "methods")


def register_report(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("folder", help="a folder written by auvctl compare")
    sp.add_argument(
        "--readme",
        metavar="FILE",
        help="also copy reproduction.md between FILE's reproduction markers (README.md)",
    )
    return run_report_cli


def run_report_cli(args: argparse.Namespace) -> int:
    from auvctl.evaluation.report import write_report

    folder = Path(args.folder)
    if not folder.is_dir():
        raise UserError(f"{folder} is not a folder written by auvctl compare")
    res = write_report(folder)
    print(f"report: regenerated tables and figures in {folder}")
    if args.readme:
        from auvctl.evaluation.reproduction import update_readme

        path = Path(args.readme)
        try:
            text = path.read_text()
            path.write_text(update_readme(text, res["reproduction"]))
        except (OSError, ValueError) as exc:
            raise UserError(f"--readme {path}: {exc}") from None
        print(f"report: reproduction tables and claims copied into {path}")
    return 0
