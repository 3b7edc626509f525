"""``auvctl train METHOD``: train (or resume) a learned method; checkpoints in ``--out``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from auvctl.errors import UserError


def register_train(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("method", help="what to train: ppo")
    sp.add_argument("--scenarios", default="all", help="comma-separated training scenarios, or all")
    sp.add_argument("--steps", type=int, default=None, help="total environment steps")
    sp.add_argument("--seed", type=int, default=0, help="training seed (default 0)")
    sp.add_argument("--out", default=None, help="folder (default runs/train/METHOD-seedS)")
    sp.add_argument("--resume", action="store_true", help="continue from --out/checkpoint")
    return run_train


def run_train(args: argparse.Namespace) -> int:
    from auvctl.hdao.config import METHOD_CONFIGS
    from auvctl.hdao.trainer import Trainer
    from auvctl.training.checkpoint import CheckpointError
    from auvctl.world.scenarios import SCENARIOS

    if args.method not in METHOD_CONFIGS:
        raise UserError(
            f"cannot train {args.method!r}: trainable methods are {', '.join(METHOD_CONFIGS)}"
        )
    if args.steps is not None and args.steps < 1:
        raise UserError("--steps must be at least 1")
    if args.seed < 0:
        raise UserError("--seed must be non-negative")
    if args.scenarios == "all":
        scen = tuple(SCENARIOS)
    else:
        scen = tuple(s.strip() for s in args.scenarios.split(",") if s.strip())
        bad = [s for s in scen if s not in SCENARIOS]
        if bad or not scen:
            raise UserError(
                f"unknown scenario {bad[0] if bad else ''!r}; choose from "
                f"{', '.join(SCENARIOS)} or all"
            )
    cfg = dataclasses.replace(METHOD_CONFIGS[args.method], seed=args.seed, scenarios=scen)
    if args.steps is not None:
        cfg = dataclasses.replace(cfg, total_steps=args.steps)
    out = Path(args.out or f"runs/train/{args.method}-seed{args.seed}")
    trainer = Trainer(cfg, out, log=lambda m: sys.stderr.write(m + "\n"))
    if args.resume:
        try:
            trainer.load()
        except (CheckpointError, ValueError) as exc:
            raise UserError(f"--resume: {exc}") from None
        sys.stderr.write(f"resumed at step {trainer.step} (update {trainer.update})\n")
    elif (out / "checkpoint.json").exists():
        raise UserError(
            f"{out} already holds a training run; pass --resume to continue it "
            "or choose another --out"
        )
    trainer.train()
    print(
        f"train: {args.method} reached step {trainer.step} in {trainer.wall:.0f} s; "
        f"policy in {out}/policy.json, curves in {out}/train.csv and {out}/eval.csv"
    )
    return 0
