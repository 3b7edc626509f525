"""``auvctl train METHOD``: train (or resume) a learned method; checkpoints in ``--out``.

Trainers are found by name (lazy module names, like the controller registry): each module
has ``default_config(method)`` and ``TRAINER`` (a :class:`~auvctl.training.base.TrainerBase`
subclass).  The HDAO family and ``ppo`` share :mod:`auvctl.hdao.trainer`; ``capf-td3``
uses stable-baselines3's TD3 in :mod:`auvctl.baselines.capf_td3.train`.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.errors import UserError
from auvctl.safeio import check_writable
from auvctl.training.runlog import configure, parse_sets

#: method -> the module with its ``default_config`` and ``TRAINER``
TRAINERS: dict[str, str] = {
    "ppo": "auvctl.hdao.cli",
    "hdao": "auvctl.hdao.cli",
    "hdao-co": "auvctl.hdao.cli",
    "hdao-dcpa": "auvctl.hdao.cli",
    "hdao-tcpa": "auvctl.hdao.cli",
    "hdao-paper": "auvctl.hdao.cli",
    "hdao-dr": "auvctl.hdao.cli",
    "capf-td3": "auvctl.baselines.capf_td3.train",
}


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help=f"what to train: {', '.join(TRAINERS)}")
    sp.add_argument("--scenarios", default="all", help="comma-separated training scenarios, or all")
    sp.add_argument("--steps", type=int, default=None, help="total environment steps")
    sp.add_argument("--seed", type=int, default=None, help="training seed (default 0)")
    sp.add_argument(
        "--seeds",
        default=None,
        metavar="SPEC",
        help="train several seeds at once, e.g. 0-4 or 0,2,5: each a resumable run in "
        "--out/METHOD-seedS (--out default runs/train)",
    )
    sp.add_argument(
        "--workers", type=int, default=0, help="with --seeds: runs at once (default: cores)"
    )
    sp.add_argument(
        "--executor",
        default="process",
        choices=("process", "ray"),
        help="with --seeds: process (default, this machine) or ray (RAY_ADDRESS: a cluster)",
    )
    sp.add_argument("--out", default=None, help="folder (default runs/train/METHOD-seedS)")
    sp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a training setting (VALUE as JSON, e.g. --set action_repeat=1 "
        '--set \'env={"current": "none"}\'); recorded in config.json',
    )
    sp.add_argument(
        "--tensorboard",
        action="store_true",
        help="also log the curves to TensorBoard in --out/tensorboard (pip install "
        "'auvctl[tensorboard]'); the CSV files stay the record",
    )
    sp.add_argument(
        "--resume",
        action="store_true",
        help="continue from --out/checkpoint if there is one (else start)",
    )
    return run


def run_folder(parent: Path, method: str, seed: int) -> Path:
    """Where seed ``seed`` of ``method`` trains: ``parent/METHOD-seedS``."""
    return parent / f"{method}-seed{seed}"


def _scenarios(text: str) -> tuple[str, ...]:
    from auvctl.world.scenarios import SCENARIOS

    if text == "all":
        return tuple(SCENARIOS)
    scen = tuple(s.strip() for s in text.split(",") if s.strip())
    bad = [s for s in scen if s not in SCENARIOS]
    if bad or not scen:
        raise UserError(
            f"unknown scenario {bad[0] if bad else ''!r}; choose from {', '.join(SCENARIOS)} or all"
        )
    return scen


def trainer_module(method: str) -> Any:
    """The module with ``method``'s ``default_config`` and ``TRAINER`` (needs the ``train``
    extra: torch and stable-baselines3)."""
    try:
        return importlib.import_module(TRAINERS[method])
    except ImportError as exc:
        if exc.name and exc.name.split(".")[0] in ("torch", "stable_baselines3"):
            raise UserError(
                f"auvctl train needs {exc.name.split('.')[0]}: pip install 'auvctl[train]' "
                "(make setup installs it)"
            ) from None
        raise


def _config(args: argparse.Namespace, seed: int, scen: tuple[str, ...]) -> Any:
    """The method's configuration with ``--set`` (a bad setting is one line)."""
    default = trainer_module(args.method).default_config(args.method)
    try:
        return configure(default, seed, scen, args.steps, parse_sets(args.set))
    except (TypeError, ValueError) as exc:
        raise UserError(f"--set: {exc}") from None


def _build(args: argparse.Namespace, seed: int, scen: tuple[str, ...], out: Path) -> Any:
    """The method's trainer (its configuration checked first)."""
    cfg = _config(args, seed, scen)
    trainer_cls = trainer_module(args.method).TRAINER
    try:
        return trainer_cls(cfg, out, lambda m: sys.stderr.write(m + "\n"))
    except (TypeError, ValueError) as exc:  # a setting of the wrong type or range
        raise UserError(f"--set: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from auvctl.training.checkpoint import CheckpointError

    if args.method not in TRAINERS:
        raise UserError(
            f"cannot train {args.method!r}: trainable methods are {', '.join(TRAINERS)}"
        )
    if args.steps is not None and args.steps < 1:
        raise UserError("--steps must be at least 1")
    if args.seed is not None and args.seed < 0:
        raise UserError("--seed must be non-negative")
    scen = _scenarios(args.scenarios)
    if args.tensorboard and importlib.util.find_spec("tensorboard") is None:
        raise UserError("--tensorboard needs TensorBoard: pip install 'auvctl[tensorboard]'")
    if args.seeds is not None:
        return _run_seeds(args, scen)
    if args.workers or args.executor != "process":
        raise UserError("--workers and --executor go with --seeds")
    seed = args.seed or 0
    out = Path(args.out) if args.out else run_folder(Path("runs/train"), args.method, seed)
    check_writable(out / "checkpoint.json", "--out")
    if not args.resume and (out / "checkpoint.json").exists():
        raise UserError(
            f"{out} already holds a training run; pass --resume to continue it "
            "or choose another --out"
        )
    trainer = _build(args, seed, scen, out)
    if args.resume and (out / "checkpoint.json").exists():
        try:
            trainer.load()
        except (CheckpointError, ValueError) as exc:
            raise UserError(f"--resume: {exc}") from None
        except (KeyError, TypeError, IndexError, RuntimeError) as exc:  # a damaged checkpoint
            raise UserError(
                f"--resume: {out}/checkpoint.json is incomplete or damaged "
                f"({type(exc).__name__}: {str(exc)[:200]}); nothing was changed: resume from "
                "another copy, or train into a new --out"
            ) from None
        sys.stderr.write(f"resumed at step {trainer.env_steps}\n")
    if args.tensorboard:
        trainer.enable_tensorboard(out / "tensorboard")
    try:
        trainer.train()
    finally:
        trainer.close()
    print(
        f"train: {args.method} reached step {trainer.env_steps} in {trainer.wall:.0f} s; "
        f"policy in {out}/policy.json, curves in {out}/train.csv and {out}/eval.csv"
    )
    return 0


def _run_seeds(args: argparse.Namespace, scen: tuple[str, ...]) -> int:
    """``--seeds``: one resumable single-seed run per seed, in parallel."""
    import os

    from auvctl.training.seeds import parse_seeds, run_local, run_ray, seed_command

    seeds = parse_seeds(args.seeds)
    if args.seed is not None:
        raise UserError("give --seed or --seeds, not both")
    if args.workers < 0:
        raise UserError("--workers must be 0 (one per core) or more")
    parent = Path(args.out or "runs/train").resolve()  # absolute: Ray workers share it
    outs = {s: run_folder(parent, args.method, s) for s in seeds}
    held = [str(o) for o in outs.values() if (o / "checkpoint.json").exists()]
    if held and not args.resume:
        raise UserError(
            f"{held[0]} already holds a training run; pass --resume to continue "
            f"{'them' if len(held) > 1 else 'it'} or choose another --out"
        )
    _config(args, seeds[0], scen)  # the settings, checked once here
    extra = [] if args.scenarios == "all" else ["--scenarios", args.scenarios]
    if args.steps is not None:
        extra += ["--steps", str(args.steps)]
    for item in args.set:
        extra += ["--set", item]
    if args.tensorboard:
        extra.append("--tensorboard")
    jobs = [(s, seed_command(args.method, s, outs[s], extra)) for s in seeds]
    log = lambda m: sys.stderr.write(m + "\n")  # noqa: E731
    if args.executor == "ray":
        codes = run_ray(jobs, log)
    else:
        codes = run_local(jobs, args.workers or min(len(seeds), os.cpu_count() or 1), log)
    failed = sorted(s for s, c in codes.items() if c != 0)
    mistakes = sorted(s for s in failed if codes[s] == 2)  # a user error: rerunning won't help
    print(
        f"train: {args.method} seeds {', '.join(map(str, seeds))}: "
        f"{len(seeds) - len(failed)} finished in {run_folder(parent, args.method, 0).parent}"
        + (f"; seed(s) {', '.join(map(str, mistakes))} stopped at an error (the [seed S] "
           "lines above say which)" if mistakes else "")
        + (f"; seed(s) {', '.join(str(s) for s in failed if s not in mistakes)} failed "
           "(rerun with --resume to continue)" if set(failed) - set(mistakes) else "")
    )  # fmt: skip
    return 2 if mistakes else (1 if failed else 0)
