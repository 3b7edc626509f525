"""What ``auvctl confirm`` writes: ``verdicts.md`` / ``verdicts.csv`` / ``secondary.csv``,
``confirm.json`` (the sealed inputs and counts) and the append-only ``history.jsonl``, whose
every line is one run of the protocol (the report shows them all)."""

from __future__ import annotations

import csv
import json
import math
import os
from dataclasses import asdict
from pathlib import Path
from typing import Any

from auvctl.evaluation.confirm_archive import BEFORE
from auvctl.evaluation.protocol import Protocol

COLUMNS = ("hypothesis", "family", "kind", "metric", "a", "b", "condition", "seeds_a",
           "seeds_b", "delta", "ci_lo", "ci_hi", "margin", "p_support", "p_support_adj",
           "p_refute", "p_refute_adj", "power", "verdict", "decide", "per_scenario")  # fmt: skip
UNITS = {"success": ("points", 100.0), "rud_tv_deg": ("deg", 1.0), "time_s": ("s", 1.0)}


def _vs(b: str, metric: str, condition: str = "nominal") -> str:
    """What a comparison is against: a method, or an at-least claim's target value (a
    success rate 1.0 reads "100 %"), and its held-out condition."""
    try:
        value = float(b)
        b = f"{100 * value:g} %" if metric == "success" else f"{value:g} {UNITS[metric][0]}"
    except ValueError:
        pass
    return b if condition == "nominal" else f"{b} ({condition})"


def _bold(prev: dict[str, Any] | None) -> dict[str, str] | None:
    return None if prev is None else {k: f"**{v}**" for k, v in prev.get("verdicts", {}).items()}


def _row(c: Any) -> dict[str, Any]:
    d = asdict(c)
    d["ci_lo"], d["ci_hi"] = d.pop("ci")
    d["per_scenario"] = json.dumps({k: [round(x, 5) for x in v] for k, v in c.per_scenario.items()})
    return {k: (round(v, 6) if isinstance(v, float) else v) for k, v in d.items() if k in COLUMNS}


def _fmt(x: float, metric: str) -> str:
    scale = UNITS[metric][1]
    return "nan" if not math.isfinite(x) else f"{x * scale:+.1f}"


def _p(p: float) -> str:
    return "nan" if not math.isfinite(p) else ("< 1e-4" if p < 1e-4 else f"{p:.3g}")


def claim_rows(p: Protocol, comps: list[Any]) -> list[tuple[Any, str, list[Any]]]:
    """(hypothesis, claim verdict, its comparisons) in the protocol's order."""
    from auvctl.evaluation.confirm_stats import claim_verdict

    out = []
    for h in p.hypotheses:
        cs = [c for c in comps if c.hypothesis == h.id]
        out.append((h, claim_verdict([c.verdict for c in cs]), cs))
    return out


def verdicts_markdown(p: Protocol, comps: list[Any], sec: list[dict[str, Any]],
                      meta: dict[str, Any]) -> str:  # fmt: skip
    """The verdict table (primary), the comparisons, and the secondary tests."""
    md = [
        f"Confirmatory run of {meta['date']} at commit `{str(meta.get('git_commit', '?'))[:12]}`:"
        f" sealed base seed {meta['seed']} (derived from code `{meta['code_fingerprint']}`, "
        f"weights `{meta['weights_digest'][:12]}`, protocol `{meta['protocol_digest'][:12]}`), "
        f"{meta['episodes']} episodes per scenario ({meta['heldout_episodes']} per held-out "
        f"condition), alpha = {p.alpha}, Holm within each family. Primary: across training "
        "seeds (every seed's policy; RMPC and APF with their episode-level variance)."
        + (
            f" The sealed episodes took {meta['episode_cpu_s'] / 3600:.1f} CPU-hours (the sum of "
            f"their wall times) on {meta['platform']}."
            if "episode_cpu_s" in meta
            else ""
        ),
        "",
        "| id | claim | verdict | evidence (primary, across seeds) |",
        "|---|---|---|---|",
    ]
    for h, word, cs in claim_rows(p, comps):
        ev = "; ".join(
            f"vs {_vs(c.b, c.metric, c.condition)}: "
            f"{_fmt(c.delta, c.metric)} [{_fmt(c.ci[0], c.metric)}, {_fmt(c.ci[1], c.metric)}]"
            f" {UNITS[c.metric][0]}, p = {_p(c.p_support)} (Holm {_p(c.p_support_adj)}), "
            f"power {c.power:.2f}: {c.verdict}"
            + (f" (would decide: {c.decide})" if c.decide else "")
            for c in cs
        )
        md.append(f"| {h.id} | {h.claim} | **{word}** | {ev} |")
    md += [
        "",
        "Estimates favour the first method when positive (for rudder and time: the other's "
        "minus its own); intervals are the one-sided tests' two-sided 90 % bounds; power is at"
        " the margin (superiority: a true difference of one margin; non-inferiority and "
        "at-least: no true difference). Per scenario (untested): verdicts.csv.",
        "",
        "Secondary (the shipped policies, paired per episode, Holm within the same families):",
        "",
        "| id | comparison | metric | pairs | mean difference | p (Holm) | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sec:
        md.append(
            f"| {r['hypothesis']} | {r['a']} vs {_vs(r['b'], r['metric'])} | {r['metric']} | "
            f"{r['pairs']} | "
            f"{_fmt(r['mean'], r['metric'])} | {_p(r['p_support'])} ({_p(r['p_support_adj'])}) "
            f"| {r['verdict']} |"
        )
    return "\n".join(md) + "\n"


def exploratory_verdicts(results: Path) -> dict[str, str]:
    """The paper protocol's (exploratory) verdict of each paper claim, ``P1``-``P8`` in the
    order of :data:`auvctl.evaluation.reproduction.CLAIMS`, from a results folder (its
    episodes and training seeds, as ``reproduction.md`` decides them); {} without one."""
    from auvctl.evaluation.report import load_episodes, seed_episodes
    from auvctl.evaluation.reproduction import combined_verdict, evaluate_claims

    if not (results / "episodes.csv").is_file() or not (results / "run.json").is_file():
        return {}
    meta = json.loads((results / "run.json").read_text())
    claims = evaluate_claims(load_episodes(results), seed_episodes(results, meta))
    return {f"P{i}": combined_verdict(v, vs) for i, (_, _, v, vs) in enumerate(claims, 1)}


def _was(now: str, prev: dict[str, str] | None, key: str) -> str:
    """``now``, and the previous run's value where it differs: "x (was y)"."""
    old = (prev or {}).get(key)
    return now if old is None or old == now else f"{now} (was {old})"


def _previous_said(prev: dict[str, Any], out: Path) -> str:
    where = f"{out.as_posix()}/{BEFORE}/{prev['seed']}"
    return (f"the previous sealed run (decided {prev['date'][:10]}, base seed {prev['seed']}, "
            f"code `{prev['code_fingerprint']}`, weights `{prev['weights_digest'][:12]}`; "
            f"[{where}]({where}/confirm.json))")  # fmt: skip


def readme_markdown(p: Protocol, comps: list[Any], meta: dict[str, Any],
                    out: Path = Path("results/confirm"),
                    prev: dict[str, Any] | None = None) -> str:  # fmt: skip
    """The README's block: one line per claim (its verdict, the primary estimates, and the
    exploratory verdict of the paper protocol's episodes in ``out``'s parent, where one
    exists), with the run that decided it; the full tables are in verdicts.md.  With
    ``prev`` (:func:`~auvctl.evaluation.confirm_archive.previous_run`), every verdict that
    moved since that run also gives its old value."""
    before = meta["exploratory"] if "exploratory" in meta else exploratory_verdicts(out.parent)
    words = {h.id: w for h, w, _ in claim_rows(p, comps)}
    moved = prev is not None and any(
        prev.get(k, {}).get(i) not in (None, v)
        for k, now in (("verdicts", words), ("exploratory", before))
        for i, v in now.items()
    )  # fmt: skip
    md = [
        f"Decided on {meta['date'][:10]} on sealed episodes (base seed {meta['seed']}, "
        f"{meta['episodes']} per scenario, {meta['heldout_episodes']} per held-out condition;"
        f" code `{meta['code_fingerprint']}`, weights `{meta['weights_digest'][:12]}`), "
        f"alpha = {p.alpha} with Holm's correction within each family. Primary estimates "
        "across training seeds [90 % interval]."
        + (f" The last column is the exploratory verdict on the paper protocol's episodes "
           f"([{out.parent.as_posix()}/reproduction.md]({out.parent.as_posix()}/"
           "reproduction.md)), where the claim is one of the paper's."
           if before else ""),
        "",
        "| id | claim | verdict | estimate |" + (" exploratory |" if before else ""),
        "|---|---|---|---|" + ("---|" if before else ""),
    ]  # fmt: skip
    for h, word, cs in claim_rows(p, comps):
        ev = "; ".join(
            f"vs {_vs(c.b, c.metric, c.condition)} "
            f"{_fmt(c.delta, c.metric)} [{_fmt(c.ci[0], c.metric)}, {_fmt(c.ci[1], c.metric)}]"
            f" {UNITS[c.metric][0]}"
            for c in cs
        )
        md.append(f"| {h.id} | {h.claim} | {_was(f'**{word}**', _bold(prev), h.id)} | {ev} |"
                  + (f" {_was(before.get(h.id, '-'), (prev or {}).get('exploratory'), h.id)} |"
                     if before else ""))  # fmt: skip
    if prev is not None:
        md += ["", f"\"was\": the verdict of {_previous_said(prev, out)}, where it differs"
               + ("." if moved else "; no verdict moved.")]  # fmt: skip
    if "episode_cpu_s" in meta:
        hours = meta["episode_cpu_s"] / 3600
        md += ["", f"The sealed episodes took {hours:.1f} CPU-hours (the sum of their wall "
               "times, every run of the history that played some) on "
               f"{meta['platform']}."]  # fmt: skip
    md += ["", "Every comparison, its power and what would decide an inconclusive one: "
           f"[{out.as_posix()}/verdicts.md]({out.as_posix()}/verdicts.md)."]  # fmt: skip
    return "\n".join(md) + "\n"


HEADLINE_INTRO = (
    "On the sealed episodes: Avoid % as the mean over each method's policies (its training "
    "seeds) [lowest, highest]; Rud: mean total rudder variation over successful episodes."
)


def readme_headline_markdown(head: list[dict[str, Any]], meta: dict[str, Any],
                             out: Path = Path("results/confirm"),
                             prev: dict[str, Any] | None = None,
                             summary: str = "") -> str:  # fmt: skip
    """The README's headline block: :func:`headline_markdown` with its episodes named, and
    with ``prev`` every figure beside the previous sealed run's where it moved; then
    ``summary`` (:func:`verdict_summary`)."""
    was = prev.get("headline") if prev else None
    table = headline_markdown(head, was)
    said = ""
    if was:
        said = f' "was": the figure of {_previous_said(prev, out)}' + (
            ", where it moved." if "(was " in table else "; no figure moved."
        )
    return (
        f"{HEADLINE_INTRO} {meta['episodes']} episodes per scenario, the same for every "
        f"policy (sealed base seed {meta['seed']}; [{out.as_posix()}/headline.md]"
        f"({out.as_posix()}/headline.md))."
        + said
        + "\n\n"
        + table
        + (f"\n{summary}\n" if summary else "")
    )


def verdict_summary(p: Protocol, comps: list[Any]) -> str:
    """A list: the claims the sealed episodes supported and refuted, in words, and the
    inconclusive ones by id (the verdict table has them all)."""
    by: dict[str, list[Any]] = {"supported": [], "refuted": [], "inconclusive": []}
    for h, word, _ in claim_rows(p, comps):
        by.setdefault(word, []).append(h)
    said = [f"- **{word}**: " + "; ".join(f"{h.claim} ({h.id})" for h in by[word])
            for word in ("supported", "refuted") if by[word]]  # fmt: skip
    if by["inconclusive"]:
        said.append("- **inconclusive**: " + ", ".join(h.id for h in by["inconclusive"]))
    return "By the confirmatory verdicts below:\n\n" + "\n".join(said)


def headline_markdown(head: list[dict[str, Any]], was: list[dict[str, Any]] | None = None) -> str:
    """Every method x scenario: Avoid % (mean over its policies [lowest, highest]) and rudder;
    with ``was`` (an earlier run's headline rows), each mean (not the seed range) beside its
    earlier value where the two differ as printed (a method or scenario the earlier run
    lacks: none)."""
    scen = list(dict.fromkeys(h["scenario"] for h in head))
    old = {(h["method"], h["scenario"]): h for h in was or []}
    md = ["| method | policies | " + " | ".join(f"Avoid % {s}" for s in scen) + " | "
          + " | ".join(f"Rud deg {s}" for s in scen) + " |",
          "|---|---|" + "---|" * (2 * len(scen))]  # fmt: skip
    for m in dict.fromkeys(h["method"] for h in head):
        cells = {h["scenario"]: h for h in head if h["method"] == m}

        prior = {s: old.get((m, s), {}) for s in scen}
        a = [f"{_fig(cells[s], prior[s], 'avoid_pct', 1)} [{cells[s]['avoid_min']:.1f}, "
             f"{cells[s]['avoid_max']:.1f}]" for s in scen]  # fmt: skip
        r = [_fig(cells[s], prior[s], "rud_deg", 0) for s in scen]
        md.append(f"| {m} | {cells[scen[0]]['policies']} | " + " | ".join(a + r) + " |")
    return "\n".join(md) + "\n"


def _num(x: float | None, digits: int) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{x:.{digits}f}"


def _fig(now: dict[str, Any], before: dict[str, Any], key: str, digits: int) -> str:
    """One headline figure ("-" where none), and its earlier value where it differs as
    printed."""
    old = {key: _num(before[key], digits)} if key in before else None
    return _was(_num(now[key], digits), old, key)


def write_outputs(
    out: Path, p: Protocol, comps: list[Any], sec: list[dict[str, Any]], meta: dict[str, Any],
    head: list[dict[str, Any]] | None = None, prev: dict[str, Any] | None = None,
) -> None:  # fmt: skip
    """verdicts.md / .csv, secondary.csv, headline.md (with ``prev``'s figures where they
    moved) and confirm.json in ``out``."""
    from auvctl.provenance import git_commit

    meta = {**meta, "git_commit": git_commit()}
    with (out / "verdicts.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, COLUMNS, lineterminator="\n")
        w.writeheader()
        w.writerows(_row(c) for c in comps)
    if sec:
        with (out / "secondary.csv").open("w", newline="") as fh:
            w = csv.DictWriter(fh, list(sec[0]), lineterminator="\n")
            w.writeheader()
            w.writerows(sec)
    (out / "confirm.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
    if head:
        was = prev.get("headline") if prev else None
        (out / "headline.md").write_text(HEADLINE_INTRO + "\n\n" + headline_markdown(head, was))
    (out / "verdicts.md").write_text(verdicts_markdown(p, comps, sec, meta) + history_markdown(out))


def _history_line(meta: dict[str, Any], **extra: Any) -> None:
    from auvctl.provenance import git_commit

    out = Path(meta["out"])
    line = {
        "date": meta["date"], "commit": git_commit(), "seed": meta["seed"],
        "code_fingerprint": meta["code_fingerprint"], "weights_digest": meta["weights_digest"],
        "protocol_digest": meta["protocol_digest"], "episodes": meta["episodes"], **extra,
    }  # fmt: skip
    for key in ("why", "moved_aside"):
        if meta.get(key):
            line[key] = meta[key]
    out.mkdir(parents=True, exist_ok=True)
    with (out / "history.jsonl").open("a") as fh:
        fh.write(json.dumps(line, sort_keys=True) + "\n")
        fh.flush()
        os.fsync(fh.fileno())


def record_start(meta: dict[str, Any], done: int) -> None:
    """Append a ``started`` line before any sealed episode runs, so that a run that is
    killed (Ctrl-C, a closed shell, a script that ran ``make confirm`` unasked) still shows
    in the history; ``done`` is how many sealed episodes earlier runs left to resume."""
    _history_line(meta, started=True, resumed_episodes=done, verdicts={})


def append_history(out: Path, p: Protocol, comps: list[Any], meta: dict[str, Any]) -> None:
    """One line per finished run, appended (never rewritten): date, commit, digests, seed,
    verdicts; called before :func:`write_outputs`, whose report shows the whole history."""
    _history_line({**meta, "out": out},
                  verdicts={h.id: word for h, word, _ in claim_rows(p, comps)})  # fmt: skip


def history(out: Path) -> list[dict[str, Any]]:
    """Every recorded run of the protocol, oldest first."""
    path = out / "history.jsonl"
    if not path.exists():
        return []
    return [json.loads(ln) for ln in path.read_text().splitlines() if ln.strip()]


def _note(r: dict[str, Any]) -> str:
    why = f" (why: {r['why']})" if r.get("why") else ""
    if r.get("aborted"):
        return f" aborted: {r['aborted']}"
    if r.get("started"):
        moved = f"; the earlier run moved to {r['moved_aside']}" if r.get("moved_aside") else ""
        return (f" started (resuming {r.get('resumed_episodes', 0)} sealed episodes{moved})"
                f"{why}")  # fmt: skip
    return why


def history_markdown(out: Path) -> str:
    """The whole history as a table (every look at sealed episodes shows)."""
    runs = history(out)
    if not runs:
        return ""
    ids = list(dict.fromkeys(k for r in runs for k in r.get("verdicts", {})))
    md = ["", "Every run of the protocol (results/confirm/history.jsonl, append-only):", "",
          "| date | commit | seed | weights | " + " | ".join(ids) + " |",
          "|---|---|---|---|" + "---|" * len(ids)]  # fmt: skip
    for r in runs:
        md.append(f"| {r['date']} | `{r['commit'][:10]}` | {r['seed']} | "
                  f"`{r.get('weights_digest', '?')[:10]}` | "
                  + " | ".join(r.get("verdicts", {}).get(i, "-") for i in ids)
                  + _note(r) + " |")  # fmt: skip
    return "\n".join(md) + "\n"
