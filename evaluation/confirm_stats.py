"""The confirmatory statistics: every comparison's estimate, interval, one-sided tests,
power and the three-valued verdict (docs/protocol.md gives the reasoning).

**Primary, across training seeds.**  A method's score is one number per policy: the mean
over the hypothesis' scenarios (equal weight) of the per-scenario success rate, or of the
mean rudder variation / mission time over successful episodes.  The difference
``delta = A - B`` (``B - A`` for rudder and time, so that positive always favours A) is
tested with Welch's t over the training seeds, with each method's episode-level variance
added (the within-policy variance of its score, estimated from its episodes: binomial with
Agresti-Coull's +2/+4 for success, s^2 / n for the others).  For a learned method the
seed variance is floored at its episode-level variance / k; a method without training
seeds (RMPC, APF) enters with its episode-level variance alone, never as a fixed number.
Degrees of freedom: Welch-Satterthwaite (k - 1 per learned method, n - 1 per fixed one).

**Tests** (one-sided, level ``alpha``; margin ``m``): superiority supports on
H0: delta <= 0 and refutes on H0: delta >= 0 (A significantly worse) or on equivalence
(TOST within +-m), the smaller of the two refuting p doubled (Bonferroni); non-inferiority
supports on H0: delta <= -m and refutes on H0: delta >= -m; at-least is non-inferiority
against a constant.  Holm's step-down correction (statsmodels' ``multipletests``) is
applied within each family, to the supporting and to the refuting p separately.  A
comparison is *supported* when its adjusted supporting p < alpha, *refuted* when its
adjusted refuting p < alpha, *inconclusive* otherwise; a claim of several comparisons is
supported when all are, refuted when any is.

**Secondary, the shipped policies per episode**: the paired per-episode differences on the
same episodes, z-tests of their mean (statsmodels ``DescrStatsW``) with the same margins,
kinds and Holm families, labelled secondary.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import stats as st

LOWER_IS_BETTER = ("rud_tv_deg", "time_s")
MAX_SEEDS, MAX_EPISODES = 200, 100_000  # the search range of "what would decide it"


@dataclass(frozen=True)
class Scores:
    """One method's per-policy scores on one metric: ``pooled`` (k,), ``per_scenario``
    (k, S), ``within`` (k,) the episode-level variance of each pooled score, ``n`` the
    episodes per scenario, and whether the policies are training seeds."""

    pooled: np.ndarray
    per_scenario: np.ndarray
    within: np.ndarray
    within_scenario: np.ndarray
    n: int
    seeded: bool


def _cell(rows: list[dict[str, Any]], metric: str) -> tuple[float, float]:
    """(score, episode-level variance of the score) of one policy in one scenario."""
    if metric == "success":
        x = sum(bool(r["success"]) for r in rows)
        n = len(rows)
        pt = (x + 2) / (n + 4)  # Agresti-Coull: never a zero variance
        return x / n, pt * (1 - pt) / n
    vals = np.array([float(r[metric]) for r in rows if r["success"]], dtype=float)
    vals = vals[np.isfinite(vals)]
    if vals.size < 2:
        return math.nan, math.nan
    return float(vals.mean()), float(vals.var(ddof=1) / vals.size)


def scores(
    rows: list[dict[str, Any]], policies: list[str], scenarios: tuple[str, ...], metric: str,
    seeded: bool,
) -> Scores:  # fmt: skip
    """The :class:`Scores` of ``policies`` (registry names) from episode rows."""
    by: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        by.setdefault((r["method"], r["scenario"]), []).append(r)
    cells = np.array([[_cell(by[(p, s)], metric) for s in scenarios] for p in policies])
    per, var = cells[..., 0], cells[..., 1]
    n = min(len(by[(p, s)]) for p in policies for s in scenarios)
    S = len(scenarios)
    return Scores(per.mean(axis=1), per, var.sum(axis=1) / S**2, var, n, seeded)


@dataclass(frozen=True)
class Comparison:
    """One tested comparison (A against B or against a value)."""

    hypothesis: str
    family: str
    kind: str
    metric: str
    a: str
    b: str
    condition: str
    delta: float  # positive favours A (after the margin's sign convention: see module)
    se: float
    df: float
    ci: tuple[float, float]  # two-sided 1 - 2 alpha interval (the one-sided tests' bounds)
    margin: float
    p_support: float
    p_refute: float
    power: float  # at the smallest effect of interest (see power_at)
    seeds_a: int
    seeds_b: int
    per_scenario: dict[str, tuple[float, float, float]] = field(default_factory=dict)
    p_support_adj: float = math.nan
    p_refute_adj: float = math.nan
    verdict: str = ""
    decide: str = ""


def _parts(x: Scores) -> tuple[float, float, float]:
    """(seed variance component, episode component, df) of a method's mean score."""
    k = x.pooled.size
    within = float(np.nanmean(x.within))
    if not x.seeded:
        return 0.0, within, max(x.n - 1, 1)
    s2 = float(np.var(x.pooled, ddof=1)) if k > 1 else 0.0
    return max(s2 - within, 0.0) / k, within / k, max(k - 1, 1)


def _se_df(parts: list[tuple[float, float, float]], seed_scale: float = 1.0,
           ep_scale: float = 1.0) -> tuple[float, float]:  # fmt: skip
    terms = [(sv * seed_scale + ev * ep_scale, d) for sv, ev, d in parts]
    var = sum(t for t, _ in terms)
    den = sum(t * t / d for t, d in terms if t > 0)
    return math.sqrt(var), (var * var / den if den > 0 else math.inf)


def _scaled(a: Scores, b: Scores | None, k: float, n_mult: float) -> tuple[float, float]:
    """SE and df with k seeds per learned method and n_mult times the episodes."""
    out = []
    for x in (a, b):
        if x is None:
            continue
        sv, ev, d = _parts(x)
        kk = x.pooled.size
        if x.seeded:
            out.append((sv * kk / k, ev * kk / k / n_mult, max(k - 1, 1)))
        else:
            out.append((0.0, ev / n_mult, d))
    return _se_df(out)


def power_at(effect: float, se: float, df: float, alpha: float) -> float:
    """Power of a one-sided level-alpha t test whose true standardised shift is
    ``effect / se``."""
    if not se > 0:
        return math.nan
    return float(st.t.sf(st.t.ppf(1 - alpha, df) - effect / se, df))


def compare(a: Scores, b: Scores | None, value: float | None, kind: str, metric: str,
            margin: float, alpha: float) -> dict[str, Any]:  # fmt: skip
    """Estimate, SE, df, interval, one-sided p-values and power of one comparison."""
    sign = -1.0 if metric in LOWER_IS_BETTER else 1.0
    mean_a = float(np.mean(a.pooled))
    mean_b = float(np.mean(b.pooled)) if b is not None else float(value)
    delta = sign * (mean_a - mean_b)
    parts = [_parts(a)] + ([_parts(b)] if b is not None else [])
    se, df = _se_df(parts)
    if not se > 0 or not math.isfinite(delta):
        raise ValueError(f"a comparison of zero or undefined spread ({metric}): se = {se}")
    tq = st.t.ppf(1 - alpha, df)
    if kind == "superiority":
        p_sup = st.t.sf(delta / se, df)
        p_opp = st.t.cdf(delta / se, df)
        p_eq = max(st.t.sf((delta + margin) / se, df), st.t.cdf((delta - margin) / se, df))
        p_ref = min(1.0, 2 * min(p_opp, p_eq))
        power = power_at(margin, se, df, alpha)
    else:  # noninferiority, at-least: H0 delta <= -margin
        p_sup = st.t.sf((delta + margin) / se, df)
        p_ref = st.t.cdf((delta + margin) / se, df)
        power = power_at(margin, se, df, alpha)
    return {"delta": delta, "se": se, "df": df, "ci": (delta - tq * se, delta + tq * se),
            "p_support": float(p_sup), "p_refute": float(p_ref), "power": power}  # fmt: skip


def _column(x: Scores, j: int) -> Scores:
    """Scenario ``j`` of ``x`` alone."""
    return Scores(x.per_scenario[:, j], x.per_scenario[:, [j]], x.within_scenario[:, j],
                  x.within_scenario[:, [j]], x.n, x.seeded)  # fmt: skip


def per_scenario(
    a: Scores, b: Scores | None, value: float | None, metric: str,
    scenarios: tuple[str, ...], alpha: float,
) -> dict[str, tuple[float, float, float]]:  # fmt: skip
    """Descriptive per-scenario estimates (delta, lower, upper), untested."""
    sign = -1.0 if metric in LOWER_IS_BETTER else 1.0
    out = {}
    for j, s in enumerate(scenarios):
        parts = [_parts(_column(a, j))] + ([_parts(_column(b, j))] if b is not None else [])
        se, df = _se_df(parts)
        mb = float(np.nanmean(b.per_scenario[:, j])) if b is not None else float(value)
        d = sign * (float(np.nanmean(a.per_scenario[:, j])) - mb)
        tq = st.t.ppf(1 - alpha, df) if se > 0 else 0.0
        out[s] = (d, d - tq * se, d + tq * se)
    return out


def holm(ps: list[float], alpha: float) -> list[float]:
    """Holm-adjusted p-values (statsmodels' multipletests)."""
    from statsmodels.stats.multitest import multipletests

    if not ps:
        return []
    return [float(p) for p in multipletests(ps, alpha=alpha, method="holm")[1]]


def adjust(comps: list[Comparison], alpha: float) -> list[Comparison]:
    """Holm within each family, then each comparison's verdict."""
    import dataclasses

    out = list(comps)
    for fam in dict.fromkeys(c.family for c in comps):
        idx = [i for i, c in enumerate(comps) if c.family == fam]
        sup = holm([comps[i].p_support for i in idx], alpha)
        ref = holm([comps[i].p_refute for i in idx], alpha)
        for i, ps, pr in zip(idx, sup, ref, strict=True):
            word = "supported" if ps < alpha else "refuted" if pr < alpha else "inconclusive"
            out[i] = dataclasses.replace(comps[i], p_support_adj=ps, p_refute_adj=pr,
                                         verdict=word)  # fmt: skip
    return out


def claim_verdict(words: list[str]) -> str:
    """A claim of several comparisons: supported if all are, refuted if any is."""
    if words and all(w == "supported" for w in words):
        return "supported"
    return "refuted" if "refuted" in words else "inconclusive"


def what_decides(a: Scores, b: Scores | None, delta: float, margin: float,
                 alpha: float, target: float, n_mult: float = 1.0,
                 kind: str = "superiority", family_size: int = 1,
                 as_here: bool = True) -> str:  # fmt: skip
    """For an inconclusive comparison: the training seeds per learned method, or the
    episodes per scenario, that would give ``target`` power, assuming the true difference
    equals the estimate.

    The effect is the estimate's distance from the test's null boundary (the estimate for
    superiority; the estimate plus the margin for non-inferiority and at-least), at least
    half the margin. The level is ``alpha / family_size``, Holm's strictest step (halved
    for a superiority claim whose estimate is against it: its refutation is two-sided),
    so the answer never promises a decision that the correction would withhold. With
    ``as_here`` (a decided run), a design that already has the power says so; the plan's
    projections (``as_here=False``) name the design alone."""
    dist = delta if kind == "superiority" else delta + margin
    effect = max(abs(dist), 0.5 * margin)
    level = alpha / max(family_size, 1) / (2 if kind == "superiority" and delta < 0 else 1)
    seeded = a.seeded or (b is not None and b.seeded)
    k_now = max(a.pooled.size, b.pooled.size if b is not None else 1)
    n_now = round(a.n * n_mult)
    now = power_at(effect, *_scaled(a, b, k_now, n_mult), level)
    if now >= target:  # the design suffices: the estimate fell short of its test by chance
        where = (f"{k_now} training seeds per learned method at {n_now} episodes per scenario"
                 if seeded else f"{math.ceil(a.n * n_mult)} episodes per scenario at {k_now} "
                 "seeds")  # fmt: skip
        return f"{where}, as here ({now:.0%} power at this estimate)" if as_here else where
    if seeded:
        for k in range(k_now + 1, MAX_SEEDS + 1):
            if power_at(effect, *_scaled(a, b, k, n_mult), level) >= target:
                return f"{k} training seeds per learned method at {n_now} episodes per scenario"
    for mult in np.geomspace(n_mult, MAX_EPISODES / max(a.n, 1), 60)[1:]:
        if power_at(effect, *_scaled(a, b, k_now, float(mult)), level) >= target:
            return f"{math.ceil(a.n * mult)} episodes per scenario at {k_now} seeds"
    return (f"not within {MAX_SEEDS} seeds or {MAX_EPISODES} episodes per scenario "
            f"(effect {effect:.3g})")  # fmt: skip


# ----------------------------------------------------------------- secondary
def paired_test(d: np.ndarray, kind: str, margin: float) -> tuple[float, float, float]:
    """(mean, supporting p, refuting p) of paired per-episode differences ``d`` (positive
    favours A), z-tests of the mean with statsmodels' ``DescrStatsW``."""
    from statsmodels.stats.weightstats import DescrStatsW

    d = np.asarray(d, float)
    d = d[np.isfinite(d)]
    if d.size < 2:
        return math.nan, 1.0, 1.0
    mean = float(d.mean())
    if float(d.var()) == 0.0:  # every pair equal: the tests are decided by the mean alone
        lo = 0.0 if kind == "superiority" else -margin
        sup = 0.0 if mean > lo else 1.0
        ref = 0.0 if (mean < lo or (kind == "superiority" and abs(mean) < margin)) else 1.0
        return mean, sup, ref
    w = DescrStatsW(d)
    if kind == "superiority":
        sup = w.ztest_mean(0.0, alternative="larger")[1]
        opp = w.ztest_mean(0.0, alternative="smaller")[1]
        eq = max(w.ztest_mean(-margin, alternative="larger")[1],
                 w.ztest_mean(margin, alternative="smaller")[1])  # fmt: skip
        return mean, float(sup), float(min(1.0, 2 * min(opp, eq)))
    sup = w.ztest_mean(-margin, alternative="larger")[1]
    ref = w.ztest_mean(-margin, alternative="smaller")[1]
    return mean, float(sup), float(ref)
