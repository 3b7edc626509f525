"""The paper's Tables 4-6 beside ours, and the paper's claims tested on our episodes.

Written by ``auvctl report DIR`` into ``DIR/reproduction.md``; ``auvctl report DIR
--readme FILE`` also copies it between FILE's reproduction markers (docs/results.md), so
the page's table is always the one the code produced from the committed ``episodes.csv``.

Every claim is decided twice.  On the shipped policies, by a paired test on the same
episodes (common random numbers):
exact McNemar on success (direction: which method succeeded alone more often), Wilcoxon
signed-rank on the episodes both methods completed (direction: the sign of the
Hodges-Lehmann shift, the location estimate of that test), two-sided, at ``ALPHA``.  A
claim that needs several comparisons holds only if every one does, and the evidence counts
the significant comparisons in each direction; a claim about a method that was not run is
"not tested".  Success claims are decided pooled over the scenarios and reported per
scenario too.  Across training seeds (:mod:`auvctl.evaluation.across_seeds`), by the
probability of improvement over every shipped seed's policy on the same episodes.  A claim
holds only where both agree.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from auvctl.evaluation import paper
from auvctl.evaluation.across_seeds import SeedScores, seeds_markdown
from auvctl.evaluation.stats import hodges_lehmann, mcnemar_exact, wilcoxon_p

ALPHA = 0.05
START = "<!-- reproduction:start (written by `auvctl report results --readme FILE`) -->"
END = "<!-- reproduction:end -->"
SCENARIO_ORDER = ("static", "low-speed", "high-speed")


@dataclass(frozen=True)
class Verdict:
    """A claim's outcome: ``holds`` (True: supported, False: not supported, None: not
    tested), ``refuted`` (the opposite was significant) and the evidence."""

    holds: bool | None
    evidence: str
    refuted: bool = False

    @property
    def word(self) -> str:
        if self.holds is None:
            return "not tested"
        return "supported" if self.holds else "refuted" if self.refuted else "inconclusive"


class Episodes:
    """Paired access to episode rows: success and metric vectors over common runs."""

    def __init__(self, rows: list[dict[str, Any]]) -> None:
        self.by = {(r["method"], r["scenario"], int(r["run"])): r for r in rows}
        self.methods = set(r["method"] for r in rows)
        self.scenarios = [s for s in SCENARIO_ORDER if any(r["scenario"] == s for r in rows)]

    def runs(self, a: str, b: str, scen: str) -> list[int]:
        ra = {k[2] for k in self.by if k[0] == a and k[1] == scen}
        rb = {k[2] for k in self.by if k[0] == b and k[1] == scen}
        return sorted(ra & rb)

    def success(self, m: str, scen: str, runs: list[int]) -> np.ndarray:
        return np.array([bool(self.by[(m, scen, i)]["success"]) for i in runs])

    def metric(self, m: str, scen: str, runs: list[int], key: str) -> np.ndarray:
        return np.array([float(self.by[(m, scen, i)][key]) for i in runs])

    def rate(self, m: str, scen: str) -> float:
        rows = [r for k, r in self.by.items() if k[0] == m and k[1] == scen]
        return 100.0 * sum(bool(r["success"]) for r in rows) / max(len(rows), 1)


def _p(p: float) -> str:
    return "nan" if math.isnan(p) else f"{p:.2g}"


@dataclass(frozen=True)
class Check:
    """One paired comparison: significant in the claim's favour (``ok``), significant the
    other way (``against``), and its evidence."""

    ok: bool
    against: bool
    text: str
    label: str = ""  # e.g. "high-speed vs RMPC"


def _better_success(ep: Episodes, a: str, b: str, scenarios: list[str]) -> Check:
    """Is ``a``'s success rate higher than ``b``'s over the pooled paired episodes?"""
    sa, sb = [], []
    for s in scenarios:
        runs = ep.runs(a, b, s)
        sa.append(ep.success(a, s, runs))
        sb.append(ep.success(b, s, runs))
    xa, xb = np.concatenate(sa), np.concatenate(sb)
    p = mcnemar_exact(xa, xb)
    only_a, only_b = int(np.sum(xa & ~xb)), int(np.sum(xb & ~xa))  # McNemar's discordant pairs
    txt = (
        f"{paper.LABELS.get(a, a)} {100 * xa.mean():.0f} % vs {paper.LABELS.get(b, b)} "
        f"{100 * xb.mean():.0f} % over {len(xa)} paired episodes ({only_a} vs {only_b} "
        f"successes alone), McNemar p = {_p(p)}"
    )
    label = f"{'/'.join(scenarios)} vs {paper.LABELS.get(b, b)}"
    return Check(only_a > only_b and p < ALPHA, only_b > only_a and p < ALPHA, txt, label)


def _smaller_metric(ep: Episodes, a: str, b: str, scen: str, key: str) -> Check:
    """Is ``a``'s ``key`` smaller than ``b``'s on the episodes both completed?  The
    direction is the sign of the Hodges-Lehmann shift of ``b - a``."""
    runs = ep.runs(a, b, scen)
    both = ep.success(a, scen, runs) & ep.success(b, scen, runs)
    xa = ep.metric(a, scen, runs, key)[both]
    xb = ep.metric(b, scen, runs, key)[both]
    if xa.size < 2:
        return Check(False, False, f"{scen} vs {paper.LABELS.get(b, b)}: {xa.size} common "
                     "successes")  # fmt: skip
    p = wilcoxon_p(xa, xb)
    d = hodges_lehmann(xb - xa)
    label = f"{scen} vs {paper.LABELS.get(b, b)}"
    txt = f"{label}: {d:+.1f} (n = {xa.size}, p = {_p(p)})"
    return Check(bool(d > 0 and p < ALPHA), bool(d < 0 and p < ALPHA), txt, label)


def _need(ep: Episodes, *methods: str) -> str | None:
    missing = [m for m in methods if m not in ep.methods]
    return f"not run: {', '.join(missing)}" if missing else None


def _all_of(checks: list[Check], what: str) -> Verdict:
    """Holds if every comparison is significant in the claim's favour; the evidence counts
    both directions and says which comparisons went against the claim."""
    ok = [c.ok for c in checks]
    against = [c.label for c in checks if c.against]
    other = f", {len(against)} significant against it ({'; '.join(against)})" if against else (
        ", none significant against it")  # fmt: skip
    lines = "; ".join(c.text for c in checks)
    return Verdict(all(ok), f"{sum(ok)} of {len(ok)} {what} in HDAO's favour{other}: {lines}",
                   bool(against))  # fmt: skip


def claim_hdao_always_avoids(ep: Episodes) -> Verdict:
    if (miss := _need(ep, "hdao")) is not None:
        return Verdict(None, miss)
    rates = {s: ep.rate("hdao", s) for s in ep.scenarios}
    txt = ", ".join(f"{s} {v:.0f} %" for s, v in rates.items())
    full = all(v == 100.0 for v in rates.values())
    return Verdict(full, f"HDAO: {txt}", not full)  # a failure refutes "100 %" literally


#: the methods the paper's Table 4 compares HDAO with
_HIGH_SPEED_RIVALS = ("rmpc", "capf-td3")
#: every other method of Tables 4-6 (the smallest-rudder claim)
_RUDDER_OTHERS = ("rmpc", "capf-td3", "hdao-co", "ppo", "hdao-dcpa", "hdao-tcpa")


def claim_only_hdao_at_high_speed(ep: Episodes) -> Verdict:
    others = [m for m in _HIGH_SPEED_RIVALS if m in ep.methods]
    if (miss := _need(ep, "hdao")) is not None or "high-speed" not in ep.scenarios:
        return Verdict(None, miss or "high-speed not run")
    if not others:
        return Verdict(None, f"not run: {', '.join(_HIGH_SPEED_RIVALS)}")
    checks = [_better_success(ep, "hdao", m, ["high-speed"]) for m in others]
    full = ep.rate("hdao", "high-speed") == 100.0
    v = _all_of(checks, "comparisons significant")
    rate = f"HDAO {ep.rate('hdao', 'high-speed'):.0f} % at high speed"
    return Verdict(bool(v.holds and full), f"{rate}; {v.evidence}", v.refuted or not full)


def _metric_claim(ep: Episodes, others: tuple[str, ...], key: str) -> Verdict:
    if (miss := _need(ep, "hdao")) is not None:
        return Verdict(None, miss)
    present = [m for m in others if m in ep.methods]
    if not present:
        return Verdict(None, f"not run: {', '.join(others)}")
    checks = [_smaller_metric(ep, "hdao", m, s, key) for s in ep.scenarios for m in present]
    return _all_of(checks, "paired comparisons significant (Hodges-Lehmann shift other - HDAO)")


def claim_smallest_rudder(ep: Episodes) -> Verdict:
    return _metric_claim(ep, _RUDDER_OTHERS, "rud_tv_deg")


def claim_fastest(ep: Episodes) -> Verdict:
    return _metric_claim(ep, _HIGH_SPEED_RIVALS, "time_s")


def _beats(other: str) -> Callable[[Episodes], Verdict]:
    def check(ep: Episodes) -> Verdict:
        if (miss := _need(ep, "hdao", other)) is not None:
            return Verdict(None, miss)
        pooled = _better_success(ep, "hdao", other, ep.scenarios)
        per = [_better_success(ep, "hdao", other, [s]) for s in ep.scenarios]
        each = "; ".join(
            f"{s}: {'significant' if c.ok else 'against' if c.against else 'not significant'} "
            f"(p = {c.text.rsplit('= ', 1)[1]})"
            for s, c in zip(ep.scenarios, per, strict=True)
        )
        return Verdict(pooled.ok, f"pooled: {pooled.text}; per scenario: {each}", pooled.against)

    return check


# ----------------------------------------------------------------- across seeds
def _seed_need(sc: SeedScores | None, *methods: str) -> str | None:
    if sc is None:
        return "no seed run (auvctl compare --methods seeds)"
    missing = [m for m in methods if not sc.has(m)]
    return f"fewer than 2 seeds run: {', '.join(missing)}" if missing else None


def _seeds_better(sc: SeedScores, a: str, others: list[str], key: str,
                  scenarios: list[str] | None = None) -> Verdict:  # fmt: skip
    """Supported when P(a better than X) has its interval above one half for every X,
    refuted when one lies below; against a method without training seeds (one fixed row,
    its episode uncertainty lost, so the interval can have zero width) it decides nothing."""
    imps = {m: sc.improvement(a, m, key, scenarios) for m in others}
    flat = [m for m in others if sc.seeds(m) == [-1]]
    if flat:
        lines = "; ".join(f"vs {paper.LABELS.get(m, m)} {i.text()}" for m, i in imps.items())
        return Verdict(None, f"{', '.join(flat)} entered as one fixed row (no training seeds; "
                       f"decided by make confirm instead): {lines}")  # fmt: skip
    ok = [i.holds for i in imps.values()]
    against = [m for m, i in imps.items() if i.against]
    lines = "; ".join(f"vs {paper.LABELS.get(m, m)} {i.text()}" for m, i in imps.items())
    other = f", {len(against)} against it" if against else ""
    n = len(sc.seeds(a))
    return Verdict(all(ok), f"{sum(ok)} of {len(ok)} above 1/2{other} ({n} seeds): {lines}",
                   bool(against))  # fmt: skip


def seeds_always_avoid(sc: SeedScores | None) -> Verdict:
    if (miss := _seed_need(sc, "hdao")) is not None:
        return Verdict(None, miss)
    med = np.nanmedian(sc.matrix("hdao"), axis=0)
    txt = ", ".join(f"{s} {100 * v:.0f} %" for s, v in zip(sc.scenarios, med, strict=True))
    full = bool(np.all(med == 1.0))
    return Verdict(full, f"median HDAO seed: {txt}", not full)


def seeds_only_hdao_high(sc: SeedScores | None) -> Verdict:
    if (miss := _seed_need(sc, "hdao")) is not None or "high-speed" not in sc.scenarios:
        return Verdict(None, miss or "high-speed not run")
    others = [m for m in _HIGH_SPEED_RIVALS if sc.has(m)]
    if not others:
        return Verdict(None, f"not run: {', '.join(_HIGH_SPEED_RIVALS)}")
    v = _seeds_better(sc, "hdao", others, "success", ["high-speed"])
    j = sc.scenarios.index("high-speed")
    med = float(np.nanmedian(sc.matrix("hdao")[:, j]))
    return Verdict(bool(v.holds and med == 1.0), f"median HDAO seed {100 * med:.0f} % at high "
                   f"speed; {v.evidence}", v.refuted or med < 1.0)  # fmt: skip


def _seeds_metric(others: tuple[str, ...], key: str) -> Callable[[SeedScores | None], Verdict]:
    def check(sc: SeedScores | None) -> Verdict:
        if (miss := _seed_need(sc, "hdao")) is not None:
            return Verdict(None, miss)
        present = [m for m in others if sc.has(m)]
        if not present:
            return Verdict(None, f"not run: {', '.join(others)}")
        return _seeds_better(sc, "hdao", present, key)

    return check


def _seeds_beats(other: str) -> Callable[[SeedScores | None], Verdict]:
    def check(sc: SeedScores | None) -> Verdict:
        if (miss := _seed_need(sc, "hdao", other)) is not None:
            return Verdict(None, miss)
        return _seeds_better(sc, "hdao", [other], "success")

    return check


#: (claim, where the paper makes it, test on the shipped policies' paired episodes,
#: test across training seeds)
CLAIMS: tuple[tuple[str, str, Callable[[Episodes], Verdict],
                    Callable[[SeedScores | None], Verdict]], ...] = (
    ("HDAO avoids (100 %) in all three scenarios", "Tables 4-6", claim_hdao_always_avoids,
     seeds_always_avoid),
    (
        "Only HDAO reaches 100 % at high speed (RMPC 91 %, C-APF-TD3 86 %)",
        "Table 4",
        claim_only_hdao_at_high_speed,
        seeds_only_hdao_high,
    ),
    ("HDAO has the smallest rudder variation", "Tables 4-6", claim_smallest_rudder,
     _seeds_metric(_RUDDER_OTHERS, "rud_tv_deg")),
    ("HDAO reaches the goal sooner than RMPC and C-APF-TD3", "Table 4", claim_fastest,
     _seeds_metric(_HIGH_SPEED_RIVALS, "time_s")),
    ("The hierarchy makes HDAO work: HDAO avoids more than flat PPO", "Table 5", _beats("ppo"),
     _seeds_beats("ppo")),
    ("CTI makes HDAO work: HDAO avoids more than HDAO-CO", "Table 5", _beats("hdao-co"),
     _seeds_beats("hdao-co")),
    ("CTI beats DCPA: HDAO avoids more than HDAO-DCPA", "Table 6", _beats("hdao-dcpa"),
     _seeds_beats("hdao-dcpa")),
    ("CTI beats TCPA: HDAO avoids more than HDAO-TCPA", "Table 6", _beats("hdao-tcpa"),
     _seeds_beats("hdao-tcpa")),
)  # fmt: skip


def combined_verdict(a: Verdict, b: Verdict) -> str:
    """Supported only where both tests support it (``a`` per episode, ``b`` across seeds),
    refuted where either found the opposite significant, inconclusive otherwise (a claim
    that is merely not shown is never called refuted)."""
    if a.holds is None:
        return "not tested"
    if a.refuted or b.refuted:
        return "refuted"
    if a.holds and b.holds is None:
        return "supported per episode; not decided across seeds"
    return "supported" if a.holds and b.holds else "inconclusive"


def evaluate_claims(
    rows: list[dict[str, Any]], seed_rows: list[dict[str, Any]] | None = None
) -> list[tuple[str, str, Verdict, Verdict]]:
    """Every claim's verdict on the paired episodes and across training seeds."""
    ep = Episodes(rows)
    sc = SeedScores(seed_rows, rows) if seed_rows else None
    return [(claim, where, test(ep), seeds(sc)) for claim, where, test, seeds in CLAIMS]


def _ci(r: dict[str, Any], key: str, digits: int) -> str:
    m = r[f"{key}_mean"]
    if math.isnan(m):
        return "-"
    return f"{m:.{digits}f} [{r[f'{key}_lo']:.{digits}f}, {r[f'{key}_hi']:.{digits}f}]"


def _paper_pm(v: tuple[float, float] | None, digits: int) -> str:
    return "-" if v is None else f"{v[0]:.{digits}f} ± {v[1]:.{digits}f}"


def reproduction_markdown(
    summary: list[dict[str, Any]],
    rows: list[dict[str, Any]],
    meta: dict[str, Any],
    seed_rows: list[dict[str, Any]] | None = None,
) -> str:
    """The side-by-side tables and the claims, as Markdown."""
    by = {(r["method"], r["scenario"]): r for r in summary}
    md = [
        f"Made by `{_command(meta)}` at commit `{str(meta.get('git_commit', '?'))[:12]}`, "
        f"base seed {meta.get('base_seed', '?')}, {meta.get('runs', '?')} runs per scenario "
        "and method (the same episodes for every method).  Ours: Avoid % [Wilson 95 % "
        "interval]; Time, MinDis (closest surface clearance) and Rud (total rudder variation) "
        "as mean [bootstrap 95 % interval] over successful runs; MinDis '-' where the method "
        "collided at least once, as the paper writes it, with the mean over its successful runs "
        "beside it.  Paper: mean ± std.",
        "",
        "| table | scenario | method | Avoid % paper | Avoid % ours | Time s paper | Time s ours "
        "| MinDis m paper | MinDis m ours | Rud deg paper | Rud deg ours |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for tname, (_, methods, table) in paper.TABLES.items():
        for s in SCENARIO_ORDER:
            for m in methods:
                c = table.get(s, {}).get(m)
                r = by.get((m, s))
                if c is None:
                    continue
                if r is None:
                    ours = ["not run"] * 4
                else:
                    md_ours = _ci(r, "min_dis_m", 2)
                    if r["collisions"]:  # the paper's rule, with what it hides beside it
                        md_ours = f"- ({md_ours} over successes)" if md_ours != "-" else "-"
                    ours = [
                        f"{r['avoid_pct']:.0f} [{r['avoid_lo']:.0f}, {r['avoid_hi']:.0f}]",
                        _ci(r, "time_s", 1),
                        md_ours,
                        _ci(r, "rud_tv_deg", 0),
                    ]
                md.append(
                    f"| {tname[-1]} | {s} | {paper.LABELS.get(m, m)} | {c[0]:g} | {ours[0]} | "
                    f"{_paper_pm(c[1], 1)} | {ours[1]} | {_paper_pm(c[2], 2)} | {ours[2]} | "
                    f"{_paper_pm(c[3], 1)} | {ours[3]} |"
                )
    if seed_rows:
        md += ["", *seeds_markdown(SeedScores(seed_rows, rows), paper.LABELS)]
    md += [
        "",
        "Claims on the paper protocol's episodes: **exploratory** (these episodes were looked "
        "at while the methods were developed; the confirmatory verdicts, on sealed episodes "
        "with Holm's correction and power, are `make confirm`'s, in results/confirm/). Decided "
        "twice, uncorrected: on the shipped policies by paired tests on the same episodes "
        f"(two-sided, alpha = {ALPHA}), and across training seeds by the probability of "
        "improvement P(HDAO better) with its stratified-bootstrap 95 % interval (supported "
        "when it lies above 1/2, refuted when below).  Supported only where both agree; "
        "refuted where either finds the opposite; inconclusive otherwise.",
        "",
        "| the paper's claim | where | verdict | per episode (shipped policies) | across seeds |",
        "|---|---|---|---|---|",
    ]
    for claim, where, v, vs in evaluate_claims(rows, seed_rows):
        md.append(
            f"| {claim} | {where} | **{combined_verdict(v, vs)}** | {v.word}: {v.evidence} | "
            f"{vs.word}: {vs.evidence} |"
        )
    md += ["", *failure_breakdown(rows)]
    return "\n".join(md) + "\n"


#: episode outcomes other than success, in the order the breakdown lists them
FAILURES = ("collision", "left_workspace", "timeout", "numerical_failure", "invalid_current",
            "controller_error")  # fmt: skip


def failure_breakdown(rows: list[dict[str, Any]]) -> list[str]:
    """Markdown lines: every method's failures by kind, per scenario (static / low / high)."""
    methods = list(dict.fromkeys(r["method"] for r in rows))
    scen = [s for s in SCENARIO_ORDER if any(r["scenario"] == s for r in rows)]
    out = [
        f"How the runs that did not succeed ended ({' / '.join(scen)}; all scenarios):",
        "",
        "| method | " + " | ".join(f.replace("_", " ") for f in FAILURES) + " |",
        "|---|" + "---|" * len(FAILURES),
    ]
    for m in methods:
        cells = []
        for f in FAILURES:
            per = [sum(r["method"] == m and r["scenario"] == s and r["outcome"] == f
                       for r in rows) for s in scen]  # fmt: skip
            cells.append(f"{' / '.join(map(str, per))}; {sum(per)}")
        out.append(f"| {paper.LABELS.get(m, m)} | " + " | ".join(cells) + " |")
    return out


def _command(meta: dict[str, Any]) -> str:
    cmd = str(meta.get("command", "auvctl compare"))
    parts = cmd.split()
    if parts and parts[0].endswith("auvctl"):
        parts[0] = "auvctl"  # the path of the caller's virtual environment says nothing
    return " ".join(parts)


def update_readme(text: str, block: str) -> str:
    """``text`` with the part between :data:`START` and :data:`END` replaced by ``block``."""
    if START not in text or END not in text:
        raise ValueError(f"the README has no reproduction markers ({START!r} ... {END!r})")
    head, rest = text.split(START, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{START}\n{block}{END}{tail}"


def readme_block(text: str) -> str:
    """The part of ``text`` between the markers (what :func:`update_readme` wrote)."""
    if START not in text or END not in text:
        raise ValueError("no reproduction markers")
    return text.split(START, 1)[1].split(END, 1)[0].removeprefix("\n")
