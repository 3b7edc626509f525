"""``auvctl bench env``: environment step time, single and batched."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from auvctl.env.config import make_config
from auvctl.env.engine import AUVAvoidCore
from auvctl.env.gym_env import AUVAvoidEnv


def _policy(rng: np.random.Generator, n: int) -> np.ndarray:
    a = rng.uniform(-0.3, 0.3, (n, 3))
    a[:, 0] = 0.0  # cruise thrust, small fin motions: episodes last
    return a


def _single(scenario: str, steps: int) -> tuple[float, float]:
    env = AUVAvoidEnv(scenario=scenario)
    rng = np.random.default_rng(0)
    core_t = gym_t = 0.0
    done_steps = 0
    seed = 0
    env.reset(seed=seed)
    while done_steps < steps:
        a = _policy(rng, 1)
        t0 = time.perf_counter()
        env.core.step(a)
        env.core.observe()
        t1 = time.perf_counter()
        core_t += t1 - t0
        env.reset(seed=seed) if env.core.outcome[0] != 0 else None
        # the full gymnasium step (with its info dict) on a fresh copy of the same call
        t2 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a[0])
        gym_t += time.perf_counter() - t2
        if term or trunc:
            seed += 1
            env.reset(seed=seed)
        done_steps += 2
    return core_t / (steps / 2), gym_t / (steps / 2)


def _batched(scenario: str, n: int, steps: int) -> float:
    core = AUVAvoidCore(make_config(scenario), n=n)
    for i in range(n):
        core.reset_env(i, i)
    core.refresh()
    rng = np.random.default_rng(0)
    a = _policy(rng, n)
    core.step(a)
    t0 = time.perf_counter()
    for _ in range(steps):
        core.step(a)
        core.observe()
    return n * steps / (time.perf_counter() - t0)


def bench_env(args: argparse.Namespace | None = None) -> tuple[dict[str, Any], str]:
    """Measure the environment; returns (JSON dict, text)."""
    quick = bool(getattr(args, "quick", False))
    scenario = "high-speed"
    _single(scenario, 200)  # warm up (numba, code generation)
    core_s, gym_s = _single(scenario, 2000 if quick else 20000)
    batched = {str(n): _batched(scenario, n, 20 if quick else 200) for n in (64, 1024)}
    result = {
        "env_step_us": core_s * 1e6,
        "gym_step_us": gym_s * 1e6,
        "batched_env_steps_per_s": batched,
        "scenario": scenario,
    }
    lines = [
        f"auvctl bench env  (scenario {scenario}, synthetic current, 6-8 obstacles)",
        f"  single env step (dynamics, obstacles, risk, observation, reward): "
        f"{core_s * 1e6:7.1f} us   (goal <= 50 us)",
        f"  single gymnasium step incl. its info dict:                          "
        f"{gym_s * 1e6:7.1f} us",
    ]
    for n, r in batched.items():
        goal = "   (goal >= 200,000 at N = 1024)" if n == "1024" else ""
        lines.append(f"  batched N = {n:>5}: {r:12,.0f} env-steps/s{goal}")
    return result, "\n".join(lines)
