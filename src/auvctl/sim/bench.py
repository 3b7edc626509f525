"""``auvctl bench sim``: single-vehicle step time and batched vehicle-steps per second."""

from __future__ import annotations

import argparse
import os
import platform
import time
from typing import Any

import numpy as np

from auvctl.model import AUVModel, initial_state
from auvctl.sim.simulator import Simulator


def _best_rate(sim: Simulator, u: np.ndarray, steps: int, repeats: int) -> float:
    """Best of ``repeats`` runs of ``steps`` steps: seconds per step call."""
    best = float("inf")
    for _ in range(repeats):
        sim.reset(initial_state(u0=1.5))
        t0 = time.perf_counter()
        for _ in range(steps):
            sim.step(u)
        best = min(best, (time.perf_counter() - t0) / steps)
    return best


def bench_sim(args: argparse.Namespace | None = None) -> tuple[dict[str, Any], str]:
    """Measure the simulator; returns (JSON dict, text table)."""
    quick = bool(getattr(args, "quick", False))
    model = AUVModel()
    one = Simulator(model, n=1)
    u1 = np.array([3.86, 0.05, -0.02])
    single = _best_rate(one, u1, 2000 if quick else 20000, 3 if quick else 5)
    batched: dict[str, float] = {}
    for n in (1, 64, 1024):
        sim = Simulator(model, n=n)
        u = np.tile(u1, (n, 1))
        steps = max(10, (20000 if quick else 400000) // n)
        per = _best_rate(sim, u, steps, 3 if quick else 5)
        batched[str(n)] = n / per
    result = {
        "single_step_us": single * 1e6,
        "batched_steps_per_s": batched,
        "backend": one.backend,
        "codegen": one.stepper.codegen_variant,
        "dt_s": one.dt,
        "rk4_substeps": model.n_substeps,
        "machine": platform.machine(),
        "cpus": os.cpu_count(),
    }
    lines = [
        f"auvctl bench sim  (backend {one.backend}/{one.stepper.codegen_variant}, "
        f"dt {one.dt} s, RK4 x {model.n_substeps} sub-steps)",
        f"  single vehicle, one step:   {single * 1e6:8.2f} us   (goal <= 5 us)",
    ]
    for n, rate in batched.items():
        goal = "   (goal >= 1,000,000 at N = 1024)" if n == "1024" else ""
        lines.append(f"  batched N = {n:>5}:         {rate:12,.0f} vehicle-steps/s{goal}")
    return result, "\n".join(lines)
