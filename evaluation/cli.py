"""``auvctl compare``, ``auvctl report`` and ``auvctl robustness``: argument set-up and run
functions."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number 0 or more, got {v}")
    return v


def _base_seed(text: str) -> int:
    """A base seed from the command line: 0 <= seed < 2^32 (the sealed confirmatory seeds
    lie above; auvctl.evaluation.seed_ranges)."""
    from auvctl.evaluation.seed_ranges import MAX_CLI_SEED

    v = _positive_int(text)
    if v >= MAX_CLI_SEED:
        raise argparse.ArgumentTypeError(f"base seeds are below 2^32 (got {v})")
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
        "training seed S, seeds runs every shipped seed of every learned method, and "
        "METHOD+shield runs METHOD under the safety layer (docs/controllers.md)",
    )
    sp.add_argument("--seed", type=_base_seed, default=2026, help="base seed (default 2026)")
    sp.add_argument("--out", default="runs/latest", help="output folder (default runs/latest)")
    sp.add_argument(
        "--workers", type=_positive_int, default=0, help="worker processes (default: one per core)"
    )
    sp.add_argument("--executor", default="process", help="process (default) or ray")
    sp.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="with --executor ray: an existing Ray cluster (host:port; default $RAY_ADDRESS, "
        "else a private local instance with --workers CPUs)",
    )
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
        "--method-option",
        action="append",
        metavar="METHOD.KEY=VALUE",
        help="an option for a method's factory (VALUE as JSON, else a string; repeatable), "
        "e.g. rmpc.horizon=30 or my-method.gain=0.8",
    )
    sp.add_argument(
        "--current",
        metavar="FILE.nc",
        help="run every method in the currents of this NetCDF file (CF or CMEMS/HYCOM/DUACS "
        "names; docs/currents.md) instead of the scenarios' synthetic field",
    )
    sp.add_argument(
        "--current-origin",
        default=None,
        metavar="LAT,LON|random",
        help="where the mission box's origin lies in the file (deg); random: a wet point "
        "per episode, at least 5 deg from the equator (default with --current)",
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
    if args.expect:
        from auvctl.evaluation.reproducibility import check_expected

        check_expected(Path(args.expect))
    if args.current_origin is not None and not args.current:
        raise UserError("--current-origin needs --current FILE.nc (the file it places)")
    if args.ray_address and args.executor != "ray":
        raise UserError("--ray-address needs --executor ray")
    if args.runs < 1:
        raise UserError("--runs must be at least 1")
    try:
        condition, overrides = combine(args.condition)
    except ValueError as exc:
        raise UserError(f"--condition: {exc}") from None
    if args.current:
        if "current" in overrides:
            raise UserError(f"--current and --condition {condition} both set the current")
        overrides["current"] = user_current(args.current, args.current_origin or "random")
        condition = f"{condition}+current={Path(args.current).name}"
    methods = _methods(args.methods, list(available_methods()), seed_methods())
    s = CompareSettings(
        scenarios=parse_list(args.scenarios, SCENARIOS, "scenarios"),
        methods=methods,
        method_options=method_options(args.method_option or [], methods),
        runs=args.runs,
        seed=args.seed,
        out=Path(args.out),
        workers=args.workers,
        executor=args.executor,
        ray_address=args.ray_address,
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
        f"{s.out}/episodes.csv, {res['wall_s']:.1f} s with {res['workers']} "
        f"worker{'s' if res['workers'] != 1 else ''}; "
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


def user_current(path: str, origin: str) -> Any:
    """The ``netcdf`` current of ``--current FILE --current-origin LAT,LON|random``,
    checked now (one line for a bad file or origin) and pinned to the file's SHA-256."""
    from auvctl.world.currents import CurrentSpec, file_sha256, make_current
    from auvctl.world.netcdf import CurrentFileError

    if origin.strip() == "random":
        where: Any = "random"
    else:
        try:
            lat, lon = (float(v) for v in origin.split(","))
        except ValueError:
            raise UserError(f"--current-origin {origin!r}: write LAT,LON (deg) or random") from None
        if not (-90 <= lat <= 90 and -360 <= lon <= 360):
            raise UserError(f"--current-origin {origin!r}: latitude or longitude out of range")
        where = (lat, lon)
    if not Path(path).exists():
        raise UserError(f"--current {path}: no such file")
    if not Path(path).is_file():
        raise UserError(f"--current {path}: not a regular file (a folder or device)")
    spec = CurrentSpec(
        "netcdf", {"path": str(Path(path).resolve()), "origin": where, "sha256": file_sha256(path)}
    )
    try:
        make_current(spec, 1)  # loads (a crop of) the file: every error is one line now
    except (CurrentFileError, ValueError, OSError) as exc:
        raise UserError(f"--current {path}: {exc}") from None
    return spec


def method_options(items: list[str], methods: list[str]) -> dict[str, dict[str, Any]]:
    """``METHOD.KEY=VALUE`` strings -> {method: {key: value}} (VALUE as JSON, else text)."""
    out: dict[str, dict[str, Any]] = {}
    for item in items:
        lhs, sep, value = item.partition("=")
        name, dot, key = lhs.strip().rpartition(".")
        if not sep or not dot or not name or not key:
            raise UserError(f"--method-option {item!r}: write METHOD.KEY=VALUE (rmpc.horizon=30)")
        if name not in methods:
            raise UserError(f"--method-option {item!r}: {name} is not among --methods")
        try:
            parsed: Any = json.loads(value)
        except json.JSONDecodeError:
            parsed = value
        out.setdefault(name, {})[key] = parsed
    return out


def _methods(text: str, known: list[str], seeded: list[str]) -> list[str]:
    """``--methods``: ``all`` (every method), ``seeds`` (every shipped training seed of the
    learned methods) or names, ``METHOD-seedS`` and ``METHOD+shield`` among them."""
    from auvctl.evaluation.compare import parse_list

    if text.strip() == "seeds":
        if not seeded:
            raise UserError("--methods seeds: no seed policies in models/*/seeds (auvctl ship)")
        return seeded
    if text.strip() == "all":
        return known
    from auvctl.evaluation.registry import SHIELD_SUFFIX

    names = [t.strip() for t in text.split(",") if t.strip()]
    # METHOD+shield: any known method under the safety layer
    parse_list(",".join(n.removesuffix(SHIELD_SUFFIX) for n in names), known + seeded, "methods")
    return list(dict.fromkeys(names))


#: the blocks ``auvctl report --readme`` writes
REPORT_BLOCKS = ("headline", "reproduction", "bench", "shield")


def register_report(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("folder", help="a folder written by auvctl compare")
    sp.add_argument(
        "--readme",
        action="append",
        default=[],
        metavar="FILE",
        help="also rewrite FILE's generated blocks (headline table, reproduction.md, bench "
        "table from FOLDER/bench.json) between their markers; repeatable",
    )
    sp.add_argument(
        "--html",
        action="store_true",
        help="also an interactive 3-D view of the saved trajectories (trajectories_3d.html; "
        "needs plotly: pip install 'auvctl[html]')",
    )
    return run_report_cli


def run_report_cli(args: argparse.Namespace) -> int:
    from auvctl.evaluation.blocks import read_targets
    from auvctl.evaluation.report import write_report

    folder = Path(args.folder)
    if not folder.is_dir():
        raise UserError(f"{folder} is not a folder written by auvctl compare")
    # checked before anything is written, against the blocks this folder can fill
    names = REPORT_BLOCKS[:2] + tuple(
        n for n, f in (("bench", "bench.json"), ("shield", "shield/episodes.csv"))
        if (folder / f).exists()
    )  # fmt: skip
    texts = read_targets(args.readme, names)
    if args.html:
        try:
            import plotly  # noqa: F401
        except ImportError:
            raise UserError("--html needs plotly: pip install 'auvctl[html]'") from None
    shield = _shield_block(folder) if args.readme else None  # checked before any write
    res = write_report(folder)
    print(f"report: regenerated tables and figures in {folder}")
    if args.html:
        from auvctl.evaluation.html3d import write_html

        print(f"report: 3-D view in {write_html(folder)}")
    if args.readme:
        import json

        from auvctl.evaluation.blocks import bench_markdown, headline_markdown, write_targets
        from auvctl.evaluation.episodes import read_run_json
        from auvctl.safeio import MIB, read_text_capped

        meta = read_run_json(folder / "run.json") if (folder / "run.json").exists() else {}
        blocks = {
            "headline": headline_markdown(res["summary"], meta),
            "reproduction": res["reproduction"],
        }
        bench = folder / "bench.json"
        if bench.exists():
            try:
                data = json.loads(read_text_capped(bench, 16 * MIB, str(bench)))
            except ValueError:
                raise UserError(f"{bench} is not a bench file (auvctl bench all --out)") from None
            blocks["bench"] = bench_markdown(data)
        if shield is not None:
            blocks["shield"] = shield
        write_targets(texts, blocks, "report")
    return 0


def _shield_block(folder: Path) -> str | None:
    """The shield block from ``folder/shield`` (every learned method alone and under the
    safety layer), or None without that folder."""
    shield = folder / "shield"
    if not (shield / "episodes.csv").exists():
        return None
    from auvctl.evaluation.blocks import shield_markdown
    from auvctl.evaluation.episodes import read_run_json
    from auvctl.evaluation.report import load_episodes

    where = shield.as_posix()
    return shield_markdown(load_episodes(shield), read_run_json(shield / "run.json"), where)


def register_robustness(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    from auvctl.evaluation.robustness_settings import (
        ROBUSTNESS_RUNS,
        ROBUSTNESS_SEED,
        SWEEP_NAMES,
    )

    sp.add_argument(
        "--sweeps",
        default="all",
        help=f"comma-separated built-in sweeps: {', '.join(SWEEP_NAMES)}, or all (default)",
    )
    sp.add_argument(
        "--sweep",
        action="append",
        metavar="KEY=V1,V2",
        help="a sweep of your own over a scenario setting, e.g. faults.delay=0,0.3,0.9 "
        "(repeatable; given alone it replaces --sweeps)",
    )
    sp.add_argument(
        "--methods",
        default="all",
        help="comma-separated method names (METHOD-seedS for a shipped training seed, "
        "METHOD+shield under the safety layer), or all",
    )
    sp.add_argument(
        "--method-option",
        action="append",
        metavar="METHOD.KEY=VALUE",
        help="an option for a method's factory, as in compare (e.g. hdao.weights=FILE for "
        "a policy of your own)",
    )
    sp.add_argument("--scenarios", default="all", help="comma-separated scenarios, or all")
    sp.add_argument(
        "--runs",
        type=_positive_int,
        default=ROBUSTNESS_RUNS,
        help=f"episodes per scenario and level (default {ROBUSTNESS_RUNS})",
    )
    sp.add_argument(
        "--seed", type=_base_seed, default=ROBUSTNESS_SEED, help=f"base seed ({ROBUSTNESS_SEED})"
    )
    sp.add_argument("--out", default="runs/robustness", help="output folder")
    sp.add_argument("--workers", type=_positive_int, default=0, help="worker processes")
    sp.add_argument(
        "--report-only",
        action="store_true",
        help="only regenerate the tables and figure from the folders in --out",
    )
    return run_robustness_cli


def run_robustness_cli(args: argparse.Namespace) -> int:
    from auvctl.evaluation.compare import parse_list
    from auvctl.evaluation.registry import available_methods, seed_methods
    from auvctl.evaluation.robustness import SWEEPS, parse_sweep, run_robustness
    from auvctl.evaluation.robustness_report import write_robustness_report
    from auvctl.world.scenarios import SCENARIOS

    custom = [parse_sweep(t) for t in args.sweep or []]
    sweeps = custom
    if not custom or args.sweeps != "all":
        sweeps = [SWEEPS[n] for n in parse_list(args.sweeps, SWEEPS, "sweeps")] + custom
    out = Path(args.out)
    if str(out).strip() in ("", "."):
        raise UserError("--out must name a folder for the results (not the current folder)")
    if args.runs < 1:
        raise UserError("--runs must be at least 1")
    if not args.report_only:
        methods = _methods(args.methods, list(available_methods()), seed_methods())
        options = method_options(args.method_option or [], methods)
        scenarios = parse_list(args.scenarios, SCENARIOS, "scenarios")
        log = lambda m: sys.stderr.write(m + "\n")  # noqa: E731
        run_robustness(
            sweeps, methods, scenarios, args.runs, args.seed, out, args.workers, log, options
        )
    n = write_robustness_report(out, list(SWEEPS.values()) + custom)  # every sweep in out
    if not n:
        raise UserError(
            f"{out} holds no robustness runs (run auvctl robustness without --report-only first)"
        )
    print(
        f"robustness: {n} cells in {out}/robustness.csv, figure {out}/robustness.png, "
        f"table {out}/robustness.md"
    )
    return 0
