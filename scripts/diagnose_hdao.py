"""Development diagnostics of a trained HDAO policy (docs/research-log.md).

Episodes are compare's episodes of a development base seed (777 unless ``--seed``), never
the seeds of the committed tables (auvctl.evaluation.seed_ranges.TABLE_SEEDS).  Three reports:

* ``weave``: per decision, the heading (rad, NED), the high level's subgoal target and the
  commanded rudder; prints per scenario the mean total heading variation (deg), heading
  reversals and commanded rudder variation (normalised units) per episode;
* ``filter``: the policy with a first-order filter on its fin commands at evaluation
  (``beta`` weight on the previous command; the policy was not trained with it);
* ``pitch``: the median, 90th percentile and largest of each episode's largest |pitch|.

Usage: ``python scripts/diagnose_hdao.py weave --weights models/hdao/seeds/seed0/policy``.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

import numpy as np

from auvctl.evaluation.registry import MethodSpec
from auvctl.evaluation.runner import EpisodeTask, run_episode
from auvctl.hdao.policy import HDAOController
from auvctl.seeds import episode_seed
from auvctl.training.models import policy_path
from auvctl.world.scenarios import get_scenario

SCENARIOS = ("static", "low-speed", "high-speed")
LOG: list[tuple[float, ...]] = []  # (decision, heading rad, target n, e, rudder) per decision


class Diagnosed(HDAOController):
    """HDAO that logs each decision and optionally filters its fin commands."""

    def __init__(self, weights: str, beta: float = 0.0) -> None:
        super().__init__(weights)
        self.beta = beta
        self._out = np.zeros(3)

    def reset(self, seed: int, world: dict[str, Any]) -> None:
        super().reset(seed, world)
        self._out = np.zeros(3)  # the fins start at zero

    def decide(self, obs: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """The policy's decision, fins filtered; ``act`` (inherited) holds it."""
        raw = super().decide(obs, info)
        out = raw.copy()
        out[1:] = self.beta * self._out[1:] + (1.0 - self.beta) * raw[1:]
        self._out = out
        LOG.append((self._k, float(info["auv_state"][5]), *self.target[:2], float(out[1])))
        return out


def make_diagnosed(weights: str, beta: float = 0.0) -> Diagnosed:
    ctrl = Diagnosed(weights, beta)
    ctrl.name = "hdao-diagnosed"  # type: ignore[misc]
    return ctrl


def _episodes(args: argparse.Namespace, scenario: str, beta: float = 0.0) -> list[dict[str, Any]]:
    spec = MethodSpec("hdao-diagnosed", f"{__name__}:make_diagnosed",
                      {"weights": args.weights, "beta": beta})  # fmt: skip
    sc = get_scenario(scenario)
    rows = []
    for i in range(args.episodes):
        seed = episode_seed("compare", args.seed, scenario, i)
        res = run_episode(EpisodeTask(spec, sc, i, seed, record_trajectory=args.cmd == "pitch"))
        if args.cmd == "pitch":
            res.row["max_pitch_deg"] = math.degrees(float(np.abs(res.trajectory["x"][:, 4]).max()))
        rows.append(res.row)
    return rows


def weave(args: argparse.Namespace) -> None:
    for scenario in args.scenarios:
        LOG.clear()
        _episodes(args, scenario)
        log = np.array(LOG)
        starts = np.flatnonzero(log[:, 0] == 0)
        tv, rev, rud = [], [], []
        for a, b in zip(starts, [*starts[1:], len(log)], strict=True):
            dpsi = np.diff(np.unwrap(log[a:b, 1]))
            tv.append(math.degrees(np.abs(dpsi).sum()))
            s = np.sign(dpsi[np.abs(dpsi) > 1e-3])
            rev.append(int((s[1:] != s[:-1]).sum()))
            rud.append(float(np.abs(np.diff(log[a:b, 4])).sum()))
        print(f"{scenario}: {len(starts)} episodes, heading variation {np.mean(tv):.0f} deg, "
              f"{np.mean(rev):.1f} heading reversals, commanded rudder variation "
              f"{np.mean(rud):.2f} (normalised) per episode")  # fmt: skip


def filtered(args: argparse.Namespace) -> None:
    for scenario in args.scenarios:
        rows = _episodes(args, scenario, args.beta)
        ok = [r for r in rows if r["outcome"] == "success"]
        rud = np.mean([r["rud_tv_deg"] for r in ok]) if ok else float("nan")
        t = np.mean([r["time_s"] for r in ok]) if ok else float("nan")
        print(f"{scenario}: beta {args.beta}: avoid {100 * len(ok) / len(rows):.0f} %, "
              f"rudder {rud:.0f} deg, time {t:.1f} s (successful runs)")  # fmt: skip


def pitch(args: argparse.Namespace) -> None:
    for scenario in args.scenarios:
        p = np.array([r["max_pitch_deg"] for r in _episodes(args, scenario)])
        print(
            f"{scenario}: largest |pitch| per episode: median {np.median(p):.0f}, "
            f"90th percentile {np.percentile(p, 90):.0f}, largest {p.max():.0f} deg"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("cmd", choices=("weave", "filter", "pitch"))
    ap.add_argument("--weights", default=str(policy_path("hdao")), help="policy stem")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=777, help="development base seed")
    ap.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    ap.add_argument("--beta", type=float, default=0.5, help="filter: weight on the previous")
    args = ap.parse_args()
    from auvctl.evaluation.seed_ranges import MAX_CLI_SEED, TABLE_SEEDS

    if args.seed in TABLE_SEEDS or args.seed >= MAX_CLI_SEED:
        ap.error(f"--seed: {args.seed} is a table's seed; diagnose on development seeds")
    {"weave": weave, "filter": filtered, "pitch": pitch}[args.cmd](args)


if __name__ == "__main__":
    main()
