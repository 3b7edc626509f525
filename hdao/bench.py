"""``auvctl bench train``: training throughput and decision latency of the learned methods."""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from auvctl.env.episode import controller_view
from auvctl.errors import UserError
from auvctl.hdao.config import METHOD_CONFIGS, TrainConfig
from auvctl.hdao.policy import HDAOController, PolicyController
from auvctl.hdao.trainer import Trainer
from auvctl.training.runlog import parse_sets, with_overrides


def _latency(fn: Callable[[], Any], n: int = 2000) -> float:
    fn()
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n * 1e6


def _shielded_latency(ctrl: HDAOController, obs: Any, info: dict[str, Any], config: Any) -> float:
    """One decision under the safety layer at its dearest: both levels, the threat check
    and the fallback's field and autopilots (``METHOD+shield``, docs/controllers.md)."""
    from auvctl.baselines.apf.controller import APFController
    from auvctl.control.shield import Shield

    sh = Shield(ctrl, APFController())
    world = {**info, "config": config}
    sh.reset(0, world)

    def worst() -> None:  # the step the fallback takes over
        ctrl._need = True
        ctrl.decide(obs, info)
        sh.threatened(info)
        sh.fallback.reset(0, world)
        sh.fallback.act(obs, info)

    return _latency(worst)


def _bench_ppo_family(
    method: str, updates: int, overrides: dict[str, Any] | None = None
) -> dict[str, Any]:
    cfg = TrainConfig.from_dict(with_overrides(METHOD_CONFIGS[method].as_dict(), overrides))
    cfg = dataclasses.replace(cfg, eval_every=10**9, checkpoint_every=10**9)
    with tempfile.TemporaryDirectory() as tmp:
        tr = Trainer(cfg, Path(tmp), log=lambda m: None)
        tr.collect()  # warm-up
        t_collect = t_learn = 0.0
        steps = 0
        for _ in range(updates):
            t0 = time.perf_counter()
            s0 = tr.step
            batch = tr.collect()
            t1 = time.perf_counter()
            tr.learn(batch)
            t2 = time.perf_counter()
            t_collect += t1 - t0
            t_learn += t2 - t1
            steps += tr.step - s0
        tr.export_policy("policy")
        cls = HDAOController if cfg.hierarchical else PolicyController
        ctrl = cls(Path(tmp) / "policy")
        core = tr.cores[0]
        obs, info = core.observe()[0], core.world_state(0)
        ctrl.reset(0, {})
        r: dict[str, Any] = {
            "env_steps_per_s": steps / (t_collect + t_learn),
            "collect_steps_per_s": steps / t_collect,
            "update_s": t_learn / updates,
        }
        if cfg.hierarchical:

            def both() -> None:
                ctrl._need = True
                ctrl.decide(obs, info)

            r["decision_us"] = _latency(both)
            r["shielded_us"] = _shielded_latency(ctrl, obs, info, core.config)
            ctrl._need = False
            ctrl._macro = -(10**9)  # keep the high level asleep: no period end, far target
            ctrl.target = (1e6, 1e6, 1e6)
            r["low_level_us"] = _latency(lambda: ctrl.decide(obs, info))
        else:
            r["decision_us"] = _latency(lambda: ctrl.decide(obs, info))
    return r


def _bench_capf_td3(decisions: int) -> dict[str, Any]:
    from auvctl.baselines.capf_td3.controller import CAPFTD3Controller
    from auvctl.baselines.capf_td3.train import TD3Config, TD3Trainer

    cfg = dataclasses.replace(TD3Config(), prefill=300, eval_every=10**9, checkpoint_every=10**9)
    with tempfile.TemporaryDirectory() as tmp:
        tr = TD3Trainer(cfg, Path(tmp), log=lambda m: None)
        tr.prefill()
        start = tr.env_steps
        t0 = time.perf_counter()
        tr.train(total_steps=start + decisions * cfg.wrapper.decision_steps)
        dt = time.perf_counter() - t0
        ctrl = CAPFTD3Controller(Path(tmp) / "policy")
        env = tr.eval_envs[0].env
        obs, info = env.reset(seed=1)
        ctrl.reset(1, {**controller_view(info), "config": env.config})

        def decide() -> None:
            ctrl._k = 0
            ctrl.act(obs, controller_view(info))

        return {
            "env_steps_per_s": (tr.env_steps - start) / dt,
            "decision_us": _latency(decide),
        }


def _one(job: tuple[str, int, dict[str, Any] | None]) -> float:
    import torch

    torch.set_num_threads(1)
    return float(_bench_ppo_family(*job)["env_steps_per_s"])


def _in_parallel(
    procs: int, method: str, updates: int, overrides: dict[str, Any] | None
) -> list[float]:
    """The PPO-family bench of ``method`` in ``procs`` processes started together."""
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(procs) as pool:
        return pool.map(_one, [(method, updates, overrides)] * procs)


def bench_train(args: argparse.Namespace | None = None) -> tuple[dict[str, Any], str]:
    """Environment steps per second, including updates, and numpy decision time."""
    quick = bool(getattr(args, "quick", False))
    updates = 1 if quick else 4
    methods = ["ppo", "hdao"] if quick else list(METHOD_CONFIGS)
    res: dict[str, Any] = {}
    overrides = parse_sets(list(getattr(args, "set", None) or []))
    try:
        cfg = TrainConfig.from_dict(with_overrides(METHOD_CONFIGS["ppo"].as_dict(), overrides))
    except (TypeError, ValueError) as exc:
        raise UserError(f"--set: {exc}") from None
    lines = [
        f"auvctl bench train  ({cfg.n_envs} environments, rollout {cfg.rollout}, batch "
        f"{cfg.batch_size}, {cfg.epochs} epochs, a decision every {cfg.action_repeat} steps, "
        "1 thread)"
    ]
    for method in methods:
        r = _bench_ppo_family(method, updates, overrides)
        res[method] = r
        res[f"{method}_env_steps_per_s"] = r["env_steps_per_s"]  # the headline figures
        extra = f", low level alone {r['low_level_us']:.1f} us" if "low_level_us" in r else ""
        if method == "hdao":
            extra += f", under the safety layer at most {r['shielded_us']:.1f} us"
        lines.append(
            f"  {method}: {r['env_steps_per_s']:,.0f} env-steps/s with updates "
            f"(collection alone {r['collect_steps_per_s']:,.0f}/s, "
            f"{r['update_s']:.2f} s per update); one decision {r['decision_us']:.1f} us"
            f"{extra} (goal <= 50 us)"
        )
    procs = int(getattr(args, "processes", 1) or 1)
    if procs > 1:
        lines.append(f"  {procs} processes at once (as {procs} seeds training side by side):")
        res["parallel"] = {"processes": procs}
        for method in ("ppo", "hdao"):
            each = _in_parallel(procs, method, updates, overrides)
            res["parallel"][method] = {"each": each, "total": sum(each)}
            lines.append(
                f"    {method}: {sum(each):,.0f} env-steps/s in all ("
                + ", ".join(f"{v:,.0f}" for v in each)
                + " each)"
            )
    r = _bench_capf_td3(200 if quick else 2000)
    res["capf-td3"] = r
    lines.append(
        f"  capf-td3: {r['env_steps_per_s']:,.0f} env-steps/s with updates; one decision "
        f"{r['decision_us']:.1f} us (actor + C-APF + autopilots; goal <= 50 us)"
    )
    return res, "\n".join(lines)
