"""``auvctl bench mpc``: RMPC decision time, with its linearise / assemble / solve split."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from auvctl.baselines.rmpc.controller import RMPCController
from auvctl.env.episode import controller_view
from auvctl.env.gym_env import AUVAvoidEnv


def bench_mpc(args: argparse.Namespace | None = None) -> tuple[dict[str, Any], str]:
    """Solve-step timings over a few high-speed episodes (seeds outside compare's)."""
    quick = bool(getattr(args, "quick", False))
    env = AUVAvoidEnv(scenario="high-speed")
    ctrl = RMPCController()
    episodes = 1 if quick else 4
    for ep in range(episodes + 1):  # the first episode warms up (compilation, caches)
        if ep == 1:
            ctrl.timings.clear()
        obs, info = env.reset(seed=900_000 + ep)
        ctrl.reset(ep, {**controller_view(info), "config": env.config})
        steps = 0
        while True:
            obs, _, term, trunc, info = env.step(ctrl.act(obs, controller_view(info)))
            steps += 1
            if term or trunc or (quick and steps >= 200):
                break
    t = np.array(ctrl.timings) * 1e3  # ms: linearise, assemble, solve
    total = t.sum(axis=1)
    res = {
        "median_ms": float(np.median(total)),
        "p99_ms": float(np.percentile(total, 99)),
        "linearise_median_ms": float(np.median(t[:, 0])),
        "assemble_median_ms": float(np.median(t[:, 1])),
        "solve_median_ms": float(np.median(t[:, 2])),
        "solves": len(total),
        "horizon": ctrl.cfg.horizon,
        "dt_mpc_s": ctrl.cfg.dt_mpc,
    }
    text = "\n".join(
        [
            f"auvctl bench mpc  (RMPC, horizon {ctrl.cfg.horizon} x {ctrl.cfg.dt_mpc} s, "
            f"{res['solves']} solves, high-speed scenario)",
            f"  per solve: median {res['median_ms']:.2f} ms (goal <= 5), "
            f"p99 {res['p99_ms']:.2f} ms (goal <= 20)",
            f"  median split: linearise {res['linearise_median_ms']:.2f} ms, assemble "
            f"{res['assemble_median_ms']:.2f} ms, OSQP {res['solve_median_ms']:.2f} ms",
        ]
    )
    return res, text
