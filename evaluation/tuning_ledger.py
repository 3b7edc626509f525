"""The tuning ledger (``auvctl tune --ledger DIR``): every trial of every study in the
storage, each method's budget, its best configuration, Optuna's parameter importances and
the objective over trials, written from the storage alone (so it regenerates).

Files in ``DIR``: ``trials.csv`` (one row per trial and per out-of-space history entry),
``budget.csv`` and ``budget.md`` (trials, steps, CPU and code versions per method),
``best.json`` (each study's best trial), ``tuned.json`` (every trainable method's tuned
settings: its family's best, the ablations and ``hdao-dr`` HDAO's, none for
``hdao-paper``), ``importances.csv``, ``objective.png``,
and ``study.db`` (a consistent copy of the storage, so a study resumes on another machine:
``auvctl tune ... --storage DIR/study.db``).
"""

from __future__ import annotations

import csv
import json
import math
import sqlite3
from pathlib import Path
from typing import Any

from auvctl.evaluation.tune import PRUNE_FROM, setting_key

TRIAL_COLUMNS = ("method", "trial", "state", "source", "objective", "success", "rud_deg",
                 "time_s", "steps", "cpu_s", "evaluations", "code", "params")  # fmt: skip


def _studies(storage: str) -> dict[str, Any]:
    import optuna

    from auvctl.evaluation.tune import storage_url

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    url = storage_url(storage)
    names = [s.study_name for s in optuna.get_all_study_summaries(url)]
    return {n: optuna.load_study(study_name=n, storage=url) for n in names}


def trial_rows(method: str, study: Any) -> list[dict[str, Any]]:
    """The ledger rows of one study, its out-of-space history after its trials."""
    from auvctl.evaluation.tuning_history import out_of_space_history

    rows = []
    for t in study.get_trials(deepcopy=False):
        a = t.user_attrs
        rows.append({
            "method": method, "trial": t.number, "state": t.state.name.lower(),
            "source": a.get("source", "tpe"),
            "objective": "" if t.value is None else round(t.value, 4),
            "success": _r(a.get("success")), "rud_deg": _r(a.get("rud_deg")),
            "time_s": _r(a.get("time_s")), "steps": a.get("steps", ""),
            "cpu_s": a.get("cpu_s", ""), "evaluations": len(t.intermediate_values),
            "code": a.get("code", ""),
            "params": setting_key(t.params),
        })  # fmt: skip
    if study.user_attrs.get("settings", {}).get("history", True):
        for e in out_of_space_history(method):
            rows.append({c: "" for c in TRIAL_COLUMNS} | {
                "method": method, "trial": "history", "state": "history",
                "source": f"history: {e['name']}", "steps": e["steps"],
                "params": json.dumps({"set": e["set"]}),
            })  # fmt: skip
    return rows


def _r(v: Any) -> Any:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else round(float(v), 4)


def budget_row(method: str, rows: list[dict[str, Any]], trial_steps: int | str) -> dict[str, Any]:
    """Counted trials (the distinct settings finished or pruned, and the out-of-space
    history), the repeats of a setting (run, not counted), the steps a trial trains and the
    CPU of one method (in all, repeats included, and per finished trial, whose mean the
    methods' budgets are sized to match); the history's CPU is not known, its training
    steps are counted."""
    ran = [r for r in rows if r["state"] in ("complete", "pruned")]
    counted, seen = [], set()
    for r in ran:  # a setting tried again (the same setting_key) counts once
        if r["params"] not in seen:
            counted.append(r)
            seen.add(r["params"])
    repeats = len(ran) - len(counted)
    counted += [r for r in rows if r["state"] == "history"]
    hist = [r for r in counted if str(r["source"]).startswith("history")]
    cpu = sum(float(r["cpu_s"]) for r in ran if r["cpu_s"] != "")
    done = [float(r["cpu_s"]) for r in rows if r["state"] == "complete" and r["cpu_s"] != ""]
    codes = {r["code"] or "unrecorded" for r in ran}
    hist_steps = sum(int(r["steps"] or 0) for r in hist if r["state"] == "history")
    evals = [int(r["evaluations"]) for r in rows if r["state"] == "complete"]
    return {
        "method": method,
        "trials": len(counted),
        "repeats": repeats,
        "complete": sum(r["state"] == "complete" for r in rows),
        "pruned": sum(r["state"] == "pruned" for r in rows),
        "history_trials": len(hist),
        "trial_steps": trial_steps,
        "cpu_hours": round(cpu / 3600, 2),
        "cpu_s_per_trial": round(sum(done) / len(done)) if done else "",
        "evaluations": max(evals) if evals else "",
        "code_versions": len(codes),
        "history_steps_m": round(hist_steps / 1e6, 1),
    }


def best_settings(method: str, study: Any) -> dict[str, Any] | None:
    """The best complete trial's parameters and training settings."""
    from optuna.trial import TrialState

    from auvctl.evaluation.search_space import FAMILY, to_settings

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if not done:
        return None
    best = max(done, key=lambda t: (t.value, -t.number))
    return {
        "trial": best.number,
        "objective": round(best.value, 4),
        "params": best.params,
        "settings": to_settings(FAMILY[method] or method, best.params),
    }


def tuned_settings(best: dict[str, Any]) -> dict[str, Any]:
    """Every trainable method's tuned training settings, from the studies' best trials:
    a method trains with its family's (the ablations and ``hdao-dr`` with HDAO's, which
    never touch the one component they change); ``hdao-paper`` keeps the paper's settings
    (empty); a method whose study has no complete trial yet is null."""
    from auvctl.evaluation.search_space import FAMILY

    out: dict[str, Any] = {}
    for method, family in FAMILY.items():
        if family is None:
            out[method] = {"from": None, "trial": None, "settings": {}}
        elif best.get(family):
            b = best[family]
            out[method] = {"from": family, "trial": b["trial"], "settings": b["settings"]}
        else:
            out[method] = None
    return out


def importances(study: Any) -> dict[str, float]:
    """Optuna's parameter importances (PED-ANOVA: numpy only, no scikit-learn) over the
    complete trials; empty when too few trials finished to tell."""
    import optuna
    from optuna.trial import TrialState

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    if len(done) < 4 or len({t.value for t in done}) < 2:
        return {}
    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
    try:
        return optuna.importance.get_param_importances(study, evaluator=evaluator)
    except (ValueError, RuntimeError, ZeroDivisionError):  # too few distinct trials
        return {}


def write_ledger(storage: str, out: Path) -> None:
    """Write every file of the ledger into ``out`` (see the module docstring)."""
    from auvctl.errors import UserError

    studies = _studies(storage)
    if not studies:
        raise UserError(f"{storage} holds no study; run auvctl tune METHOD first")
    rows, budget, best, imp = [], [], {}, []
    for method, study in studies.items():
        try:
            r = trial_rows(method, study)
            declared = study.user_attrs.get("budget") or {}  # older studies: on resume
            budget.append(budget_row(method, r, declared.get("steps", "")))
            best[method] = best_settings(method, study)
            imp += [{"method": method, "param": k, "importance": round(v, 4)}
                    for k, v in importances(study).items()]  # fmt: skip
        except (KeyError, ValueError, TypeError, AttributeError) as exc:
            what = f"{type(exc).__name__}: {exc}"
            raise UserError(
                f"{storage}: the study {method!r} is not one auvctl tune wrote ({what}); "
                "give its own --storage"
            ) from None
        rows += r
    out.mkdir(parents=True, exist_ok=True)
    _csv(out / "trials.csv", TRIAL_COLUMNS, rows)
    _csv(out / "budget.csv", tuple(budget[0]), budget)
    _csv(out / "importances.csv", ("method", "param", "importance"), imp)
    (out / "best.json").write_text(json.dumps(best, indent=1, sort_keys=True) + "\n")
    tuned = json.dumps(tuned_settings(best), indent=1, sort_keys=True)
    (out / "tuned.json").write_text(tuned + "\n")
    (out / "budget.md").write_text(budget_markdown(budget))
    plot_objective(rows, out / "objective.png")
    _backup(storage, out / "study.db")
    print(f"tune: ledger of {len(studies)} studies ({len(rows)} rows) in {out}")


def budget_markdown(budget: list[dict[str, Any]]) -> str:
    """The budget table (README, docs/tuning.md)."""
    lines = [
        "| method | counted trials | repeated settings (run, not counted) | complete | pruned | "
        "hand-tuned history (of the counted) | "
        "env-steps a trial | CPU-hours of the trials | CPU s per finished trial | "
        f"evaluations a finished trial reports (pruned from evaluation {PRUNE_FROM} on) | "
        "code versions of the trials | history's training (M env-steps, CPU not recorded) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for b in budget:
        steps = f"{int(b['trial_steps']):,}" if b["trial_steps"] != "" else "-"
        per = b["cpu_s_per_trial"] if b["cpu_s_per_trial"] != "" else "-"
        ev = b.get("evaluations", "")
        ev = "-" if ev == "" else f"{ev}" + (" (never pruned)" if ev < PRUNE_FROM else "")
        lines.append(
            f"| {b['method']} | {b['trials']} | {b.get('repeats', 0)} | {b['complete']} | "
            f"{b['pruned']} | "
            f"{b['history_trials']} | {steps} | {b['cpu_hours']:.2f} | {per} | {ev} | "
            f"{b['code_versions'] or '-'} | {b['history_steps_m']:g} |"
        )
    return "\n".join(lines) + "\n"


def readme_markdown(out: Path) -> str:
    """The README's budget block: the ledger's budget table and each method's best trial so
    far (objective on the tune-eval seeds), from the files :func:`write_ledger` wrote."""
    best = json.loads((out / "best.json").read_text())
    got = [f"{m} {b['objective']:.1f} (trial {b['trial']})" for m, b in best.items() if b]
    none = [m for m, b in best.items() if not b]
    return (
        "Equal-budget tuning (`make tune`, docs/tuning.md): counted trials and CPU per "
        "method, the hand-tuned history counted against its method's budget.\n\n"
        + (out / "budget.md").read_text()
        + "\nBest objective so far (100 x success - 0.001 x rudder - 0.0001 x time, on the "
        "tune-eval seeds): "
        + ("; ".join(got) or "none yet")
        + (f"; no complete trial yet: {', '.join(none)}" if none else "")
        + f". Ledger: [{out.as_posix()}/]({out.as_posix()}/budget.md).\n"
    )


def plot_objective(rows: list[dict[str, Any]], path: Path) -> None:
    """The objective of every complete trial, and the best so far, per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, axes = plt.subplots(1, len(methods), figsize=(4.2 * len(methods), 3.2), squeeze=False)
    for ax, m in zip(axes[0], methods, strict=True):
        pts = [(int(r["trial"]), float(r["objective"])) for r in rows
               if r["method"] == m and r["state"] == "complete"]  # fmt: skip
        if pts:
            x, y = zip(*sorted(pts), strict=True)
            best = [max(y[: i + 1]) for i in range(len(y))]
            ax.plot(x, y, "o", ms=4, label="trial")
            ax.step(x, best, where="post", label="best so far")
            ax.legend(loc="best", fontsize=8)
        else:
            ax.text(0.5, 0.5, "no complete trial yet", ha="center", va="center",
                    transform=ax.transAxes)  # fmt: skip
        ax.set_title(m)
        ax.set_xlabel("trial")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel("objective (success %, tie-breaks)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _csv(path: Path, columns: tuple[str, ...], rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, columns, lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def _backup(storage: str, dest: Path) -> None:
    """A consistent copy of a SQLite storage (SQLite's online backup)."""
    if "://" in storage and not storage.startswith("sqlite:///"):
        return  # a server database: nothing to copy
    src = Path(storage.removeprefix("sqlite:///"))
    if src.resolve() == dest.resolve():
        return
    tmp = dest.with_suffix(".tmp")
    with sqlite3.connect(src) as a, sqlite3.connect(tmp) as b:
        a.backup(b)
    tmp.replace(dest)
