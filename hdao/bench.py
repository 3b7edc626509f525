"""``auvctl bench train``: training throughput and decision latency of the learned methods."""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from pathlib import Path
from typing import Any

from auvctl.hdao.config import METHOD_CONFIGS
from auvctl.hdao.policy import PolicyController
from auvctl.hdao.trainer import Trainer


def bench_train(args: argparse.Namespace | None = None) -> tuple[dict[str, Any], str]:
    """Environment steps per second, including PPO updates, and numpy decision time."""
    quick = bool(getattr(args, "quick", False))
    updates = 1 if quick else 4
    res: dict[str, Any] = {}
    lines = ["auvctl bench train  (paper settings: rollout 1024, batch 64, 10 epochs, 1 thread)"]
    for method, cfg in METHOD_CONFIGS.items():
        cfg = dataclasses.replace(cfg, eval_every=10**9, checkpoint_every=10**9)
        with tempfile.TemporaryDirectory() as tmp:
            tr = Trainer(cfg, Path(tmp), log=lambda m: None)
            tr.collect()  # warm-up
            t_collect = t_learn = 0.0
            steps = 0
            for _ in range(updates):
                t0 = time.perf_counter()
                batch = tr.collect()
                t1 = time.perf_counter()
                tr.learn(batch)
                t2 = time.perf_counter()
                t_collect += t1 - t0
                t_learn += t2 - t1
                steps += len(batch["adv"])
            tr.export_policy("policy")
            ctrl = PolicyController(Path(tmp) / "policy")
            obs = tr.cores[0].observe()[0]
            ctrl.act(obs, {})
            n = 2000
            t0 = time.perf_counter()
            for _ in range(n):
                ctrl.act(obs, {})
            decision_us = (time.perf_counter() - t0) / n * 1e6
        r = {
            "env_steps_per_s": steps / (t_collect + t_learn),
            "collect_steps_per_s": steps / t_collect,
            "update_s": t_learn / updates,
            "decision_us": decision_us,
        }
        res[method] = r
        lines.append(
            f"  {method}: {r['env_steps_per_s']:,.0f} env-steps/s with updates "
            f"(collection alone {r['collect_steps_per_s']:,.0f}/s, "
            f"{r['update_s']:.2f} s per update); one decision {decision_us:.1f} us "
            "(goal <= 50 us)"
        )
    return res, "\n".join(lines)
