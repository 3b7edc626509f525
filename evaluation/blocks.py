"""Generated blocks in Markdown files: ``auvctl report DIR --readme FILE``.

A block is the text between a start and an end marker (HTML comments, invisible on
GitHub and in the documentation site).  ``auvctl report`` rewrites every block whose
markers ``FILE`` holds and leaves the rest of the file as it is, so no figure in the
README or the documentation is typed by hand:

- ``headline``: every method x scenario, Avoid % and total rudder variation, from
  ``DIR/summary.csv`` (:func:`headline_markdown`);
- ``reproduction``: ``DIR/reproduction.md`` (the paper's tables beside ours and its claims
  tested; markers in :mod:`auvctl.evaluation.reproduction`);
- ``bench``: the performance figures of ``DIR/bench.json`` (written by ``auvctl bench all
  --out DIR/bench.json``), one column per machine, each named by its CPU
  (:func:`bench_markdown`);
- ``confirm``: the confirmatory verdicts, written by ``auvctl confirm --readme FILE``;
- ``confirm-headline``: every method x scenario on the sealed episodes (Avoid % over each
  method's training seeds, rudder), written by ``auvctl confirm --readme FILE``;
- ``budget``: the tuning budget per method, written by ``auvctl tune --ledger DIR --readme
  FILE``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from auvctl.evaluation import paper
from auvctl.evaluation.reproduction import END as REPRODUCTION_END
from auvctl.evaluation.reproduction import START as REPRODUCTION_START

__all__ = ["MARKERS", "bench_markdown", "block", "headline_markdown", "read_targets",
           "shield_markdown", "update_blocks", "write_targets"]  # fmt: skip

_WRITER = "(written by `auvctl report results --readme FILE`)"
#: block name -> (start marker, end marker)
MARKERS: dict[str, tuple[str, str]] = {
    "headline": (f"<!-- headline:start {_WRITER} -->", "<!-- headline:end -->"),
    "reproduction": (REPRODUCTION_START, REPRODUCTION_END),
    "bench": (f"<!-- bench:start {_WRITER} -->", "<!-- bench:end -->"),
    "confirm": ("<!-- confirm:start (written by `auvctl confirm --readme FILE`) -->",
                "<!-- confirm:end -->"),
    "confirm-headline": (
        "<!-- confirm-headline:start (written by `auvctl confirm --readme FILE`) -->",
        "<!-- confirm-headline:end -->"),
    "shield": (f"<!-- shield:start {_WRITER} -->", "<!-- shield:end -->"),
    "budget": ("<!-- budget:start (written by `auvctl tune --ledger DIR --readme FILE`) -->",
               "<!-- budget:end -->"),
}  # fmt: skip
SCENARIOS = ("static", "low-speed", "high-speed")


def update_blocks(text: str, blocks: dict[str, str]) -> tuple[str, list[str]]:
    """``text`` with every block of ``blocks`` (name -> content) whose markers it holds
    replaced; returns the new text and the names replaced.  ValueError if it holds none
    of them, or a start marker without its end."""
    done = []
    for name, content in blocks.items():
        start, end = MARKERS[name]
        if start not in text:
            continue
        head, rest = text.split(start, 1)
        if end not in rest:
            raise ValueError(f"the {name} block starts but never ends ({end!r} missing)")
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{content}{end}{tail}"
        done.append(name)
    if not done:
        names = ", ".join(MARKERS[n][0] for n in blocks)
        raise ValueError(f"no generated block's markers found (looked for {names})")
    return text, done


def read_targets(files: list[str], names: tuple[str, ...], flag: str = "--readme"
                 ) -> dict[Path, str]:  # fmt: skip
    """Each file's text, checked before any work: readable, at most 16 MiB, holding the
    markers of at least one of ``names`` (UserError otherwise, naming the file)."""
    from auvctl.errors import UserError
    from auvctl.safeio import MIB, read_text_capped

    texts = {}
    for f in files:
        path = Path(f)
        texts[path] = read_text_capped(path, 16 * MIB, f"{flag} {path}")
        try:
            update_blocks(texts[path], dict.fromkeys(names, ""))
        except ValueError as exc:
            raise UserError(f"{flag} {path}: {exc}") from None
    return texts


def write_targets(texts: dict[Path, str], blocks: dict[str, str], who: str,
                  flag: str = "--readme") -> None:  # fmt: skip
    """Rewrite ``blocks`` in every file of ``texts`` (from :func:`read_targets`), in the
    file as it is now: edits made to it while a long run worked are kept."""
    from auvctl.errors import UserError
    from auvctl.evaluation.episodes import write_text_atomic
    from auvctl.safeio import MIB, read_text_capped

    for path, text in texts.items():
        if path.exists():
            text = read_text_capped(path, 16 * MIB, f"{flag} {path}")
        try:
            new, done = update_blocks(text, blocks)
        except ValueError as exc:
            raise UserError(f"{flag} {path}: {exc}") from None
        write_text_atomic(path, new)
        print(f"{who}: {', '.join(done)} rewritten in {path}")


def block(text: str, name: str) -> str:
    """The content of block ``name`` in ``text`` (what :func:`update_blocks` wrote)."""
    start, end = MARKERS[name]
    if start not in text or end not in text.split(start, 1)[1]:
        raise ValueError(f"no {name} markers")
    return text.split(start, 1)[1].split(end, 1)[0].removeprefix("\n")


def _int(x: Any) -> str:
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "-"
    return "-" if not math.isfinite(v) else f"{v:.0f}"


def headline_markdown(summary: list[dict[str, Any]], meta: dict[str, Any]) -> str:
    """Every method x scenario: Avoid % and mean total rudder variation (deg, over the
    successful runs), in the order the methods were run."""
    by = {(r["method"], r["scenario"]): r for r in summary}
    methods = list(dict.fromkeys(r["method"] for r in summary))
    scen = [s for s in SCENARIOS if any(k[1] == s for k in by)]
    runs = meta.get("runs", "?")
    commit = str(meta.get("git_commit", "?"))[:12]
    out = [
        f"Avoid %: share of the {runs} runs per scenario that reached the goal; Rud: total "
        "rudder variation (deg), mean over the successful runs. Same episodes for every "
        f"method (base seed {meta.get('base_seed', '?')}, commit `{commit}`).",
        "",
        "| method | " + " | ".join(f"{s} Avoid % | {s} Rud deg" for s in scen) + " |",
        "|---|" + "---|---|" * len(scen),
    ]
    for m in methods:
        cells = []
        for s in scen:
            r = by.get((m, s))
            cells += [_int(r["avoid_pct"]), _int(r["rud_tv_deg_mean"])] if r else ["-", "-"]
        out.append(f"| {paper.LABELS.get(m, m)} | " + " | ".join(cells) + " |")
    return "\n".join(out) + "\n"


def _share(r: dict[str, Any], where: str) -> float | None:
    """The fallback's share of an episode's steps (``controller_stats``), or None."""
    import json
    import math

    from auvctl.errors import UserError

    try:
        stats = json.loads(r["controller_stats"] or "{}")
        v = stats.get("shield_share") if isinstance(stats, dict) else float("nan")
        v = None if v is None else float(v)
    except (ValueError, TypeError):
        v = float("nan")
    if v is not None and not math.isfinite(v):
        raise UserError(f"{where}: {r['method']} {r['scenario']} run {r.get('run')}: its "
                        "controller_stats hold no share of steps; rerun make results")  # fmt: skip
    return v


def _shield_cells(rows: list[dict[str, Any]], key: str, where: str) -> str:
    """static / low-speed / high-speed figures of one method's rows."""
    vals = []
    for s in SCENARIOS:
        rs = [r for r in rows if r["scenario"] == s]
        if key == "avoid":
            vals.append(_int(100.0 * sum(bool(r["success"]) for r in rs) / len(rs)))
        elif key == "rud":
            ok = [float(r["rud_tv_deg"]) for r in rs if r["success"]]
            vals.append(_int(sum(ok) / len(ok)) if ok else "-")
        else:
            sh = [x for x in (_share(r, where) for r in rs) if x is not None]
            vals.append(f"{100.0 * sum(sh) / len(sh):.1f}" if sh else "-")
    return " / ".join(vals)


def shield_markdown(rows: list[dict[str, Any]], meta: dict[str, Any],
                    where: str = "results/shield") -> str:  # fmt: skip
    """Every learned method alone and under the safety layer (``METHOD+shield``) on the
    same episodes (the rows of ``where``, a compare folder, and its ``run.json``): Avoid %,
    mean total rudder variation over the successful runs (deg) and the share of steps the
    fallback flew, per scenario (static / low-speed / high-speed), in the run's method
    order.  A folder that lacks episodes of one of its methods, or holds no pair, is one
    line."""
    from auvctl.errors import UserError
    from auvctl.evaluation.registry import SHIELD_SUFFIX

    methods, runs = meta.get("methods"), meta.get("runs")
    if not isinstance(methods, list) or type(runs) is not int:
        raise UserError(f"{where}/run.json names no methods and runs; rerun make results")
    by: dict[str, list[dict[str, Any]]] = {m: [] for m in methods}
    for r in rows:
        if r["method"] not in by:
            raise UserError(f"{where}: a row of {r['method']}, which run.json does not name")
        by[r["method"]].append(r)
    for m in methods:
        for s in SCENARIOS:
            n = sum(r["scenario"] == s for r in by[m])
            if n != runs:
                raise UserError(f"{where}: {m} has {n} of {runs} {s} episodes; rerun make results")
    pairs = [m for m in methods if not m.endswith(SHIELD_SUFFIX) and m + SHIELD_SUFFIX in by]
    if not pairs:
        raise UserError(f"{where} holds no method with and without the layer; rerun make results")
    out = [
        f"On the same {runs} episodes per scenario (base seed {meta.get('base_seed', '?')}; "
        f"`{where}/`), static / low-speed / high-speed: Avoid %, total rudder variation "
        "(deg, mean over the successful runs) and the share of steps the fallback flew (%).",
        "",
        "| method | Avoid % alone | Avoid % under the layer | Rud deg alone | "
        "Rud deg under the layer | fallback's share of steps, % |",
        "|---|---|---|---|---|---|",
    ]
    for m in pairs:
        a, b = by[m], by[m + SHIELD_SUFFIX]
        cells = [_shield_cells(x, k, where) for k in ("avoid", "rud") for x in (a, b)]
        out.append(f"| {paper.LABELS.get(m, m)} | " + " | ".join(cells)
                   + f" | {_shield_cells(b, 'share', where)} |")  # fmt: skip
    return "\n".join(out) + "\n"


#: (target, key in its JSON, label, unit, format) of the bench table's rows
BENCH_ROWS: tuple[tuple[str, str, str, str, str], ...] = (
    ("sim", "single_step_us", "single-vehicle RK4 step (2 sub-steps, dt = 0.1 s)", "us", ".2f"),
    ("sim", "batched_steps_per_s.1024", "batched simulator, N = 1024, one core",
     "vehicle-steps/s", ",.0f"),
    ("env", "env_step_us", "environment step, one vehicle (dynamics, obstacles, risk, "
     "observation, reward)", "us", ".1f"),
    ("env", "gym_step_us", "the same through gymnasium's `step` with its info dict", "us",
     ".1f"),
    ("env", "batched_env_steps_per_s.1024", "batched environment, N = 1024, one core",
     "env-steps/s", ",.0f"),
    ("mpc", "median_ms", "RMPC decision (linearise, assemble, solve), median", "ms", ".2f"),
    ("mpc", "p99_ms", "RMPC decision, 99th percentile", "ms", ".2f"),
)  # fmt: skip


def _get(d: dict[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(d, dict) or part not in d:
            return None
        d = d[part]
    return d


def bench_markdown(bench: dict[str, Any]) -> str:
    """One column per machine of ``bench.json`` (named by its CPU, with its platform line
    and date below the table); a figure a machine did not measure is '-'."""
    machines = bench.get("machines", [])
    if not machines:
        return "No benchmark in bench.json yet (`make bench`).\n"
    names = [m.get("cpu", "unknown CPU") for m in machines]
    out = [
        "| figure | unit | " + " | ".join(names) + " |",
        "|---|---|" + "---|" * len(names),
    ]
    for target, key, label, unit, fmt in BENCH_ROWS:
        cells = []
        for m in machines:
            v = _get(m.get("results", {}), f"{target}.{key}")
            cells.append("-" if not isinstance(v, int | float) else format(v, fmt))
        out.append(f"| {label} | {unit} | " + " | ".join(cells) + " |")
    out.append("")
    for name, m in zip(names, machines, strict=True):
        load = m.get("load_avg") or {}
        said = (
            f"; load average (1, 5, 15 min) {load.get('before')} before, {load.get('after')} after"
            if load
            else "; load average not recorded"
        )
        out.append(
            f"- {name}: `{m.get('command', 'auvctl bench all')}` on {m.get('date', '?')}, "
            f"auvctl {m.get('auvctl_version', '?')}, commit `{str(m.get('git_commit', '?'))[:12]}`;"
            f" {m.get('platform', '')}{said}"
        )
    return "\n".join(out) + "\n"
