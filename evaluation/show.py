"""``auvctl show RUN_DIR --method M --scenario S --run N --out FILE.gif``: one compare
episode again, re-simulated from its seed, as an animation.

The method and the scenario are rebuilt from ``run.json`` (its condition, a user's current
file, the method's options) and checked against the episode's row: the rebuilt episode's
configuration hash must be the row's ``config_hash`` (the same method instance, weights,
scenario, base seed and episode code), and the replay must end as the row ended. Frames are the
environment's ``rgb_array`` renders (:mod:`auvctl.env.render`); GIF through Pillow
(matplotlib's own dependency), MP4 where matplotlib finds ffmpeg.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.errors import UserError


def _scenario(meta: dict[str, Any], name: str) -> Any:
    """Scenario ``name`` as the run played it, from its condition and current file."""
    from auvctl.evaluation.conditions import combine
    from auvctl.evaluation.robustness import parse_sweep
    from auvctl.world.currents import CurrentSpec
    from auvctl.world.scenarios import get_scenario

    cond = str(meta.get("condition", "nominal")).split("+current=")[0]
    try:
        if "=" in cond:  # a robustness level: KEY=LABEL
            sweep = parse_sweep(cond)
            overrides = sweep.overrides(sweep.levels[0])
        else:
            overrides = combine(cond)[1]
    except (ValueError, UserError) as exc:
        raise UserError(f"cannot rebuild condition {cond!r}: {exc}") from None
    cur = meta.get("scenarios", {}).get(name, {}).get("current", {})
    if cur.get("name") == "netcdf":  # compare --current FILE
        kw = dict(cur["kwargs"])
        if isinstance(kw.get("origin"), list):
            kw["origin"] = tuple(kw["origin"])
        overrides["current"] = CurrentSpec("netcdf", kw)
    return get_scenario(name).with_overrides(**overrides) if overrides else get_scenario(name)


def replay(
    folder: Path, method: str, scenario: str, run: int, every: int, progress: bool = False
) -> tuple[list, str]:
    """The frames of one episode and how it ended (checked against its row); with
    ``progress``, a line on stderr every 10 frames."""
    from auvctl.env.config import make_config
    from auvctl.env.episode import controller_config, controller_view, play_episode
    from auvctl.env.gym_env import AUVAvoidEnv
    from auvctl.evaluation.compare import _hash, episode_config
    from auvctl.evaluation.registry import resolve
    from auvctl.evaluation.report import load_episodes

    meta = json.loads((folder / "run.json").read_text()) if (folder / "run.json").exists() else {}
    rows = [r for r in load_episodes(folder)
            if (r["method"], r["scenario"], r["run"]) == (method, scenario, run)]  # fmt: skip
    if not rows:
        raise UserError(f"{folder} has no episode {method} / {scenario} / run {run}")
    row = rows[0]
    sc = _scenario(meta, scenario)
    spec = resolve(method, (meta.get("method_options") or {}).get(method))
    ctrl = spec.make()
    h = _hash(episode_config(spec, sc, int(meta.get("base_seed", -1)),
                             getattr(ctrl, "weights_sha256", None)))  # fmt: skip
    if h != row["config_hash"]:
        raise UserError(
            f"cannot replay {method} / {scenario} / run {run} exactly: the method, its weights, "
            "the scenario or auvctl changed since the run (configuration hash differs)"
        )
    cfg = make_config(sc, **dict(getattr(ctrl, "env_overrides", {}) or {}))
    env = AUVAvoidEnv(config=cfg, render_mode="rgb_array")
    frames: list[np.ndarray] = []

    def reset(info: dict[str, Any]) -> None:
        ctrl.reset(int(row["seed"]), {**controller_view(info), "config": controller_config(cfg)})
        frames.append(env.render())

    total = round(sc.time_limit / sc.dt) // every + 2  # at most, if it times out

    def step(k: int, info: dict[str, Any]) -> None:
        if k % every == 0:
            frames.append(env.render())
            if progress and len(frames) % 10 == 0:
                sys.stderr.write(f"show: {len(frames)} frames (t = {info['t']:.0f} s; at "
                                 f"most {total})\n")  # fmt: skip

    act = lambda obs, info: np.asarray(ctrl.act(obs, info), dtype=np.float64)  # noqa: E731
    end = play_episode(env, act, int(row["seed"]), on_reset=reset, on_step=step)
    frames.append(env.render())
    if end.outcome != row["outcome"]:
        raise UserError(f"the replay ended as {end.outcome}, the run as {row['outcome']}")
    return frames, end.outcome


def check_output(out: Path) -> None:
    """UserError, before anything is rendered, unless ``out`` is a .gif, or an .mp4 with
    ffmpeg on the PATH."""
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise UserError(f"--out {out}: write a .gif or an .mp4")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise UserError("an .mp4 needs ffmpeg on the PATH; write a .gif instead")


def save(frames: list[np.ndarray], out: Path, fps: float) -> None:
    """Write ``frames`` as a GIF (Pillow) or MP4 (matplotlib with ffmpeg)."""
    check_output(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        from PIL import Image

        imgs = [Image.fromarray(f).convert("P", palette=Image.ADAPTIVE) for f in frames]
        imgs[0].save(out, save_all=True, append_images=imgs[1:], duration=int(1000 / fps),
                     loop=0, optimize=True)  # fmt: skip
        return
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import animation
    from matplotlib import pyplot as plt

    if not animation.writers.is_available("ffmpeg"):
        raise UserError("an .mp4 needs ffmpeg on the PATH; write a .gif instead")
    fig = plt.figure(figsize=(frames[0].shape[1] / 100, frames[0].shape[0] / 100), dpi=100)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.axis("off")
    im = ax.imshow(frames[0])
    writer = animation.FFMpegWriter(fps=fps)
    with writer.saving(fig, str(out), dpi=100):
        for f in frames:
            im.set_data(f)
            writer.grab_frame()
    plt.close(fig)


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument("folder", help="a compare folder (e.g. results)")
    sp.add_argument("--method", required=True)
    sp.add_argument("--scenario", required=True)
    sp.add_argument("--run", type=int, required=True, help="the run index (0, 1, ...)")
    sp.add_argument("--out", required=True, help="FILE.gif or FILE.mp4")
    sp.add_argument("--every", type=int, default=10, help="environment steps per frame (10)")
    sp.add_argument("--no-progress", action="store_true", help="no progress lines on stderr")
    return run


def run(args: argparse.Namespace) -> int:
    from auvctl.control.base import MethodUnavailable
    from auvctl.safeio import check_writable

    folder = Path(args.folder)
    if Path(args.out).suffix.lower() not in (".gif", ".mp4"):  # before the replay, not after
        raise UserError(f"--out {args.out}: write a .gif or an .mp4")
    check_writable(Path(args.out), "--out")
    if args.every < 1:
        raise UserError("--every must be at least 1")
    if not (folder / "episodes.csv").exists():
        raise UserError(f"{folder} is not a compare folder (no episodes.csv)")
    check_output(Path(args.out))
    try:
        frames, outcome = replay(folder, args.method, args.scenario, args.run, args.every,
                                 progress=not args.no_progress)  # fmt: skip
    except (MethodUnavailable, ValueError) as exc:
        raise UserError(str(exc).splitlines()[0]) from None
    save(frames, Path(args.out), fps=10.0 / args.every * 2)  # twice real time
    print(f"show: {len(frames)} frames of {args.method} / {args.scenario} / run {args.run} "
          f"({outcome}, as the run) -> {args.out}")  # fmt: skip
    return 0
