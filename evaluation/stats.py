"""Interval estimates and paired tests for the comparison tables."""

from __future__ import annotations

import math

import numpy as np
from scipy import stats as _st

Z95 = 1.959963984540054


def wilson_interval(successes: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (as fractions in [0, 1])."""
    if n <= 0:
        return (math.nan, math.nan)
    p = successes / n
    den = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_mean_ci(
    x: np.ndarray, seed: int = 0, n_boot: int = 2000, level: float = 0.95
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean (seeded, so tables are reproducible)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return (math.nan, math.nan)
    if x.size == 1:
        return (float(x[0]), float(x[0]))
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, (n_boot, x.size))].mean(axis=1)
    a = (1 - level) / 2
    return (float(np.quantile(means, a)), float(np.quantile(means, 1 - a)))


def mcnemar_exact(a_success: np.ndarray, b_success: np.ndarray) -> float:
    """Two-sided exact McNemar p-value for paired successes of methods A and B."""
    a = np.asarray(a_success, dtype=bool)
    b = np.asarray(b_success, dtype=bool)
    n01 = int(np.sum(a & ~b))
    n10 = int(np.sum(~a & b))
    n = n01 + n10
    if n == 0:
        return 1.0
    return float(min(1.0, 2 * _st.binom.cdf(min(n01, n10), n, 0.5)))


def wilcoxon_p(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired samples (NaN if too few pairs)."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d[np.isfinite(d)]
    if d.size < 2 or np.all(d == 0):
        return math.nan if d.size < 2 else 1.0
    return float(_st.wilcoxon(d, zero_method="wilcox").pvalue)


def paired_bootstrap_ci(
    a: np.ndarray, b: np.ndarray, seed: int = 0, n_boot: int = 2000, level: float = 0.95
) -> tuple[float, float, float]:
    """Mean of ``a - b`` over finite pairs and its percentile bootstrap interval."""
    d = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
    d = d[np.isfinite(d)]
    if d.size == 0:
        return (math.nan, math.nan, math.nan)
    lo, hi = bootstrap_mean_ci(d, seed=seed, n_boot=n_boot, level=level)
    return (float(d.mean()), lo, hi)


def hodges_lehmann(d: np.ndarray) -> float:
    """Hodges-Lehmann estimate of the location of paired differences ``d``: the median of
    all Walsh averages (d_i + d_j) / 2, i <= j; the shift the Wilcoxon signed-rank test
    tests (its sign is the direction the test found)."""
    d = np.asarray(d, dtype=float)
    if d.size == 0:
        return math.nan
    i, j = np.triu_indices(d.size)
    return float(np.median((d[i] + d[j]) / 2.0))
