"""Evidence across training seeds: every shipped seed of every learned method, run on
compare's episodes (``auvctl compare --methods seeds``), summarised as in Agarwal et al.,
"Deep Reinforcement Learning at the Edge of the Statistical Precipice" (NeurIPS 2021).

* A method's score matrix has one row per training seed and one column per scenario
  (success rate over the scenario's runs; for Time and Rud the mean over successful runs).
  Methods that are not trained (RMPC, APF) have one row.
* Interquartile mean (IQM) over all seed x scenario scores, with a 95 % percentile
  interval from the stratified bootstrap (seeds resampled within each scenario).
* Probability of improvement P(X > Y): per scenario the Mann-Whitney statistic
  U / (n_x n_y) of X's seeds against Y's (ties count one half), averaged over scenarios;
  95 % interval from the stratified bootstrap of both methods' seeds independently
  (10,000 replications; rliable's ``get_interval_estimates`` defaults to 50,000).
  An across-seed claim that X is better than Y holds when the interval's lower end is
  above 0.5.

These are rliable's ``aggregate_iqm``, ``probability_of_improvement``,
``StratifiedBootstrap`` and ``StratifiedIndependentBootstrap`` (percentile intervals),
written with numpy and scipy because rliable 1.2.0 cannot be imported beside pandas 3
(its dependency arch < 8 fails at import; README, dependencies).  The bootstrap is
seeded from the methods' names: the same data always give the same intervals.
"""

from __future__ import annotations

import math
import zlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy import stats as _st

from auvctl.evaluation.registry import SEEDED, SHIELD_SUFFIX, split_seed

REPS = 10_000  # bootstrap replications
LEVEL = 0.95
SCENARIO_ORDER = ("static", "low-speed", "high-speed")


def _rng(*names: str) -> np.random.Generator:
    return np.random.default_rng(zlib.crc32("|".join(names).encode()))


def iqm(scores: np.ndarray) -> float:
    """Interquartile mean (25 % trimmed mean) of every entry of ``scores``."""
    return float(_st.trim_mean(np.asarray(scores, float).ravel(), 0.25))


def _resample(s: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """:data:`REPS` stratified bootstrap samples (REPS, runs, tasks) of ``s`` (runs, tasks):
    runs drawn with replacement, independently within each task."""
    n, t = s.shape
    idx = rng.integers(0, n, (REPS, n, t))
    return np.take_along_axis(np.broadcast_to(s, (REPS, n, t)), idx, axis=1)


def iqm_interval(scores: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """Stratified-bootstrap percentile interval of :func:`iqm` (runs x tasks)."""
    boot = _resample(np.asarray(scores, float), rng)
    vals = _st.trim_mean(boot.reshape(REPS, -1), 0.25, axis=1)
    lo, hi = np.percentile(vals, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return float(lo), float(hi)


def _poi(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """P(X > Y) per task for stacks of runs: ``x`` (..., n_x, T), ``y`` (..., n_y, T)."""
    gt = (x[..., :, None, :] > y[..., None, :, :]).mean(axis=(-3, -2))
    eq = (x[..., :, None, :] == y[..., None, :, :]).mean(axis=(-3, -2))
    return gt + 0.5 * eq


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """P(X > Y) averaged over tasks (columns); rows are runs (training seeds)."""
    return float(_poi(np.asarray(x, float), np.asarray(y, float)).mean())


def poi_interval(x: np.ndarray, y: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """Stratified independent bootstrap interval of :func:`probability_of_improvement`."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    (nx, t), ny = x.shape, y.shape[0]
    xb = np.take_along_axis(
        np.broadcast_to(x, (REPS, nx, t)), rng.integers(0, nx, (REPS, nx, t)), 1
    )
    yb = np.take_along_axis(
        np.broadcast_to(y, (REPS, ny, t)), rng.integers(0, ny, (REPS, ny, t)), 1
    )
    vals = _poi(xb, yb).mean(axis=-1)
    lo, hi = np.percentile(vals, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return float(lo), float(hi)


@dataclass(frozen=True)
class Improvement:
    """P(X > Y) with its interval; ``holds`` when the interval lies above one half."""

    p: float
    lo: float
    hi: float

    @property
    def holds(self) -> bool:
        return self.lo > 0.5

    @property
    def against(self) -> bool:
        return self.hi < 0.5

    def text(self) -> str:
        return f"P = {self.p:.2f} [{self.lo:.2f}, {self.hi:.2f}]"


class SeedScores:
    """Score matrices (seeds x scenarios) of every method from episode rows.

    ``seed_rows``: a ``compare --methods seeds`` run (methods ``METHOD-seedS``);
    ``rows``: the main comparison (methods without training seeds join with one row).
    """

    def __init__(self, seed_rows: list[dict[str, Any]], rows: list[dict[str, Any]]) -> None:
        self.scenarios = [s for s in SCENARIO_ORDER if any(r["scenario"] == s for r in rows)]
        seeded: dict[str, dict[int, list[dict[str, Any]]]] = {}
        for r in seed_rows:
            base, seed = split_seed(r["method"])
            if seed is not None:
                seeded.setdefault(base, {}).setdefault(seed, []).append(r)
        by: dict[str, dict[int, list[dict[str, Any]]]] = {}
        for r in rows:  # report order; methods that are not trained: one row, seed -1
            m = r["method"]
            if m in seeded:
                by.setdefault(m, seeded[m])
            elif m.removesuffix(SHIELD_SUFFIX) not in SEEDED:
                by.setdefault(m, {}).setdefault(-1, []).append(r)
        for m, seeds in seeded.items():
            by.setdefault(m, seeds)
        self._rows = by

    @property
    def methods(self) -> list[str]:
        return list(self._rows)

    def seeds(self, method: str) -> list[int]:
        return sorted(self._rows.get(method, {}))

    def has(self, *methods: str) -> bool:
        """Every method is there: a learned one with at least two training seeds."""
        return all(
            m in self._rows
            and (m.removesuffix(SHIELD_SUFFIX) not in SEEDED or len(self._rows[m]) >= 2)
            for m in methods
        )

    def matrix(self, method: str, key: str = "success", scenarios: list[str] | None = None
               ) -> np.ndarray:  # fmt: skip
        """(seeds, scenarios): success rate (``key="success"``) or the mean of ``key`` over
        the successful runs (NaN where a seed has none)."""
        scen = scenarios or self.scenarios
        out = np.full((len(self.seeds(method)), len(scen)), math.nan)
        for i, sd in enumerate(self.seeds(method)):
            for j, s in enumerate(scen):
                rs = [r for r in self._rows[method][sd] if r["scenario"] == s]
                if key == "success":
                    out[i, j] = np.mean([r["success"] for r in rs]) if rs else math.nan
                else:
                    v = [float(r[key]) for r in rs if r["success"]]
                    out[i, j] = np.mean(v) if v else math.nan
        return out

    def improvement(
        self, a: str, b: str, key: str = "success", scenarios: list[str] | None = None
    ) -> Improvement:
        """P(a better than b) over seeds: higher success, or smaller ``key`` (a seed with
        no successful run in a scenario counts as the worst)."""
        xa, xb = self.matrix(a, key, scenarios), self.matrix(b, key, scenarios)
        if key != "success":  # smaller is better; no success is worst
            xa, xb = -np.nan_to_num(xa, nan=np.inf), -np.nan_to_num(xb, nan=np.inf)
        p = probability_of_improvement(xa, xb)
        lo, hi = poi_interval(xa, xb, _rng(a, b, key, *(scenarios or self.scenarios)))
        return Improvement(p, lo, hi)


def seeds_markdown(sc: SeedScores, labels: dict[str, str]) -> list[str]:
    """The across-seed table: success of every seed, the IQM and its interval."""
    out = [
        "Across training seeds (every shipped seed's policy on compare's episodes; "
        "`auvctl compare --methods seeds`): success % per seed (mean over "
        f"{' / '.join(sc.scenarios)}), the median seed per scenario, and the interquartile "
        "mean over seeds x scenarios [stratified-bootstrap 95 % interval].",
        "",
        "| method | seeds | success % per seed | median seed per scenario % | IQM % [95 %] |",
        "|---|---|---|---|---|",
    ]
    for m in sc.methods:
        mat = sc.matrix(m)
        if not mat.size or np.isnan(mat).all():
            continue
        seeds = sc.seeds(m)
        per_seed = ", ".join(f"{100 * v:.0f}" for v in np.nanmean(mat, axis=1))
        med = " / ".join(f"{100 * v:.0f}" for v in np.nanmedian(mat, axis=0))
        lo, hi = iqm_interval(mat, _rng(m, "iqm"))
        who = "-" if seeds == [-1] else ", ".join(map(str, seeds))
        out.append(f"| {labels.get(m, m)} | {who} | {per_seed} | {med} | "
                   f"{100 * iqm(mat):.1f} [{100 * lo:.1f}, {100 * hi:.1f}] |")  # fmt: skip
    return out
