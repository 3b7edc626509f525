"""Run one episode of one method: the unit of work of ``auvctl compare``.

Runs in worker processes.  Each process keeps its environments and controllers between
episodes (building them can be costly); a controller's ``reset`` must make its behaviour
independent of the episodes it saw before, which is what makes results identical for any
number of workers (tested).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from auvctl.control.base import Controller, present
from auvctl.env.config import make_config
from auvctl.env.episode import controller_config, controller_view, play_episode
from auvctl.env.gym_env import AUVAvoidEnv
from auvctl.evaluation.metrics import Recorder, episode_metrics
from auvctl.evaluation.registry import MethodSpec
from auvctl.world.scenarios import Scenario

TRAJ_EVERY = 5  # steps between trajectory samples (0.5 s at dt = 0.1 s)


@dataclass(frozen=True)
class EpisodeTask:
    """One (method, scenario, run) episode with its seed."""

    method: MethodSpec
    scenario: Scenario
    run: int
    seed: int
    record_trajectory: bool = False
    config_hash: str = ""


@dataclass
class EpisodeResult:
    """What a worker sends back: the CSV row, timing figures, optional trajectory."""

    row: dict[str, Any]
    timing: dict[str, Any]
    trajectory: dict[str, np.ndarray] | None = field(default=None)
    build: str = ""  # the simulator build that played it (``Simulator.build``)


_CACHE: dict[str, tuple[AUVAvoidEnv, Controller, Recorder]] = {}


def _setup(task: EpisodeTask) -> tuple[AUVAvoidEnv, Controller, Recorder]:
    key = json.dumps(
        [task.method.name, task.method.target, task.method.options, task.scenario.as_dict()],
        sort_keys=True,
        default=str,
    )
    hit = _CACHE.get(key)
    if hit is None:
        ctrl = task.method.make()
        cfg = make_config(task.scenario, **dict(getattr(ctrl, "env_overrides", {}) or {}))
        env = AUVAvoidEnv(config=cfg)
        hit = (env, ctrl, Recorder(env.core.max_steps))
        _CACHE[key] = hit
    return hit


def run_episode(task: EpisodeTask) -> EpisodeResult:
    """Play the episode; every failure of the controller is an outcome, never a crash."""
    env, ctrl, rec = _setup(task)
    # the worker's one-time set-up (controller, compilation) is not the episode's time
    wall0 = time.perf_counter()
    traj_t, traj_x, traj_u, traj_obs = [], [], [], []

    def sample(inf: dict[str, Any]) -> None:
        traj_t.append(inf["t"])
        traj_x.append(inf["auv_state"][:6].copy())
        traj_u.append(inf["applied_input"].copy())
        traj_obs.append(present(inf["truth"]["obstacles"])["pos"])  # the real ones

    def on_reset(info: dict[str, Any]) -> None:
        ctrl.reset(task.seed, {**controller_view(info), "config": controller_config(env.config)})
        rec.start(info)
        if task.record_trajectory:
            sample(info)

    def on_step(step: int, info: dict[str, Any]) -> None:
        rec.record(info)
        if task.record_trajectory and step % TRAJ_EVERY == 0:
            sample(info)

    end = play_episode(
        env,
        lambda obs, info: np.asarray(ctrl.act(obs, info), dtype=np.float64),
        task.seed,
        on_reset,
        on_step,
    )
    outcome, reason, step, info = end.outcome, end.reason, end.steps, end.info
    act_ns, env_ns = end.act_ns, end.env_ns
    if task.record_trajectory and (step % TRAJ_EVERY != 0):
        sample(info)
    metrics = episode_metrics(rec, env.config.scenario.dt)
    stats = ctrl.episode_stats()
    row = {
        "method": task.method.name,
        "scenario": task.scenario.name,
        "run": task.run,
        "seed": task.seed,
        "outcome": outcome,
        "reason": reason,
        "success": int(outcome == "success"),
        **metrics,
        "controller_stats": json.dumps(stats, sort_keys=True) if stats else "",
        "config_hash": task.config_hash,
    }
    wall = time.perf_counter() - wall0
    a = np.array(act_ns, dtype=float) / 1e3 if act_ns else np.array([np.nan])
    act_total = float(np.nansum(a)) / 1e6
    timing = {
        "method": task.method.name,
        "scenario": task.scenario.name,
        "run": task.run,
        "steps": len(act_ns),
        "act_median_us": float(np.nanmedian(a)),
        "act_p99_us": float(np.nanpercentile(a, 99)),
        "env_step_mean_us": env_ns / max(len(act_ns), 1) / 1e3,
        "episode_wall_s": wall,
        "harness_overhead": max(wall - act_total - env_ns / 1e9, 0.0)
        / max(act_total + env_ns / 1e9, 1e-9),
    }
    traj = None
    if task.record_trajectory:
        m = max((len(o) for o in traj_obs), default=0)
        obs_arr = np.full((len(traj_obs), m, 3), np.nan, dtype=np.float32)
        for i, o in enumerate(traj_obs):
            obs_arr[i, : len(o)] = o
        traj = {
            "t": np.asarray(traj_t, dtype=np.float32),
            "x": np.asarray(traj_x, dtype=np.float32),
            "u": np.asarray(traj_u, dtype=np.float32),
            "obstacle_pos": obs_arr,
            "obstacle_radius": env.core.obstacles.radius[0, :m].astype(np.float32),
            "goal": env.core.goal[0].astype(np.float32),
            "start": env.core.start[0].astype(np.float32),
        }
    return EpisodeResult(row=row, timing=timing, trajectory=traj, build=env.core.sim.build)
