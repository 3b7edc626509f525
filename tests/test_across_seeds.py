"""Across-seed evidence: rliable's estimators, the seed score matrices, the claims."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from auvctl.evaluation.across_seeds import (
    SeedScores,
    iqm,
    iqm_interval,
    poi_interval,
    probability_of_improvement,
)
from auvctl.evaluation.registry import resolve, split_seed
from auvctl.evaluation.reproduction import evaluate_claims


def test_probability_of_improvement_is_the_mann_whitney_statistic():
    rng = np.random.default_rng(3)
    x, y = rng.random((5, 3)).round(1), rng.random((4, 3)).round(1)
    ref = np.mean([mannwhitneyu(x[:, t], y[:, t]).statistic / 20 for t in range(3)])
    assert probability_of_improvement(x, y) == pytest.approx(ref)
    assert probability_of_improvement(x, x) == 0.5
    assert probability_of_improvement(x, y) + probability_of_improvement(y, x) == pytest.approx(1)


def test_intervals_are_seeded_and_contain_the_estimate():
    x = np.array([[0.9, 1.0, 0.8], [1.0, 1.0, 0.9], [0.95, 0.97, 0.9]])
    a = iqm_interval(x, np.random.default_rng(1))
    assert a == iqm_interval(x, np.random.default_rng(1))
    assert a[0] <= iqm(x) <= a[1]
    y = x - 0.5
    lo, hi = poi_interval(x, y, np.random.default_rng(2))
    assert lo > 0.5 and hi == 1.0  # every seed of x beats every seed of y
    lo, hi = poi_interval(x, x, np.random.default_rng(2))
    assert lo < 0.5 < hi


def _rows(method, rates, runs=20, rud=100.0):
    out = []
    for scen, rate in zip(("static", "low-speed", "high-speed"), rates, strict=True):
        for i in range(runs):
            ok = i < round(rate * runs)
            out.append({"method": method, "scenario": scen, "run": i, "success": int(ok),
                        "outcome": "success" if ok else "collision", "time_s": 50.0,
                        "rud_tv_deg": rud, "min_dis_m": 1.0})  # fmt: skip
    return out


def test_claims_are_decided_per_episode_and_across_seeds():
    main = _rows("hdao", (1, 1, 1)) + _rows("ppo", (0.5, 0.5, 0.5))
    seeds = []
    for s in range(4):
        seeds += _rows(f"hdao-seed{s}", (1, 1, 0.95 + 0.05 * (s % 2)))
        seeds += _rows(f"ppo-seed{s}", (0.5, 0.6, 0.4 + 0.1 * s))
    claims = {c[0]: c[2:] for c in evaluate_claims(main, seeds)}
    per_ep, across = claims["The hierarchy makes HDAO work: HDAO avoids more than flat PPO"]
    assert per_ep.holds and across.holds and "4 seeds" in across.evidence
    always = claims["HDAO avoids (100 %) in all three scenarios"][1]
    assert always.holds is False and "high-speed 98 %" in always.evidence  # median seed
    # a single good seed is not enough across seeds
    seeds_bad = _rows("hdao-seed0", (1, 1, 1)) + [
        r for s in range(1, 4) for r in _rows(f"hdao-seed{s}", (0.5, 0.5, 0.5))
    ] + [r for s in range(4) for r in _rows(f"ppo-seed{s}", (0.5, 0.6, 0.5))]  # fmt: skip
    per_ep, across = {c[0]: c[2:] for c in evaluate_claims(main, seeds_bad)}[
        "The hierarchy makes HDAO work: HDAO avoids more than flat PPO"
    ]
    assert per_ep.holds and not across.holds
    assert evaluate_claims(main)[0][3].holds is None  # no seed run: not tested
    # one seed of a learned method is not an across-seed test; the shipped policy's rows
    # never stand in for the missing seeds
    one = _rows("hdao-seed0", (1, 1, 1)) + [
        r for s in range(4) for r in _rows(f"ppo-seed{s}", (0.5, 0.5, 0.5))
    ]
    across = {c[0]: c[3] for c in evaluate_claims(main, one)}[
        "The hierarchy makes HDAO work: HDAO avoids more than flat PPO"
    ]
    assert across.holds is None and "fewer than 2 seeds run: hdao" in across.evidence


def test_the_verdict_needs_both_tests_and_tells_refuted_from_not_shown():
    from auvctl.evaluation.reproduction import Verdict, combined_verdict

    yes, no, untested = Verdict(True, ""), Verdict(False, ""), Verdict(None, "")
    against = Verdict(False, "", refuted=True)
    assert combined_verdict(yes, yes) == "supported"
    assert combined_verdict(yes, no) == combined_verdict(no, yes) == "inconclusive"
    assert combined_verdict(no, untested) == "inconclusive"
    assert combined_verdict(yes, against) == combined_verdict(against, yes) == "refuted"
    assert combined_verdict(yes, untested) == "supported per episode; not decided across seeds"
    assert combined_verdict(untested, yes) == "not tested"
    assert (no.word, against.word, yes.word) == ("inconclusive", "refuted", "supported")


def test_a_method_without_seeds_decides_nothing_across_seeds():
    from auvctl.evaluation.reproduction import _seeds_better

    main = _rows("rmpc", (1, 1, 1)) + _rows("hdao", (1, 1, 1))
    sc = SeedScores(_rows("hdao-seed0", (1, 1, 1)) + _rows("hdao-seed1", (1, 1, 1)), main)
    v = _seeds_better(sc, "hdao", ["rmpc"], "success")
    assert v.holds is None and "one fixed row" in v.evidence


def test_seed_scores_join_fixed_methods_with_one_row():
    main = _rows("rmpc", (1, 1, 0.9)) + _rows("hdao", (1, 1, 1))
    sc = SeedScores(_rows("hdao-seed0", (1, 1, 1)) + _rows("hdao-seed2", (1, 0.5, 1)), main)
    assert sc.seeds("rmpc") == [-1] and sc.seeds("hdao") == [0, 2]
    assert sc.matrix("hdao")[1].tolist() == [1.0, 0.5, 1.0]
    assert np.isnan(SeedScores(_rows("hdao-seed0", (0, 0, 0)), main).matrix("hdao", "time_s")).all()


def test_seed_method_names_resolve_to_the_seed_policy():
    assert split_seed("hdao-co-seed3") == ("hdao-co", 3)
    assert split_seed("rmpc-seed3") == ("rmpc-seed3", None)
    spec = resolve("hdao-dcpa-seed4")
    assert spec.options["weights"].endswith("models/hdao-dcpa/seeds/seed4/policy")
    with pytest.raises(ValueError):
        resolve("nonsense-seed1")
