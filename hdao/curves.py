"""``auvctl plot curves DIR...``: training curves in the style of the paper's Fig. 5.

Each DIR is a training folder (``auvctl train``).  Runs are grouped by method; for every
scenario the figure shows the mean deterministic-evaluation return (and, below, the success
rate) over the seeds against environment steps, with a 95 % t-interval across seeds.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np

from auvctl.errors import UserError
from auvctl.figures import save_figure


def _read(folder: Path) -> tuple[str, dict[str, dict[int, tuple[float, float]]]]:
    cfg = folder / "config.json"
    ev = folder / "eval.csv"
    if not cfg.exists() or not ev.exists():
        raise UserError(f"{folder} is not a training folder (needs config.json and eval.csv)")
    method = json.loads(cfg.read_text()).get("method", folder.name)
    data: dict[str, dict[int, tuple[float, float]]] = {}
    with ev.open() as fh:
        for r in csv.DictReader(fh):
            data.setdefault(r["scenario"], {})[int(r["step"])] = (
                float(r["mean_return"]),
                float(r["success_rate"]),
            )
    return method, data


def _band(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    mean = np.nanmean(values, axis=0)
    n = np.sum(np.isfinite(values), axis=0)
    sd = np.nanstd(values, axis=0, ddof=1) if values.shape[0] > 1 else np.zeros_like(mean)
    from scipy import stats  # here: `auvctl plot --help` stays fast

    half = np.where(n > 1, stats.t.ppf(0.975, np.maximum(n - 1, 1)) * sd / np.sqrt(n), 0.0)
    return mean, mean - half, mean + half


def plot_curves(folders: list[Path], out: Path) -> Path:
    """Draw the curves of ``folders`` into ``out`` (.png and .pdf); returns the PNG path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs: dict[str, list[dict[str, dict[int, tuple[float, float]]]]] = {}
    for f in folders:
        method, data = _read(Path(f))
        runs.setdefault(method, []).append(data)
    scenarios = sorted(
        {s for rs in runs.values() for d in rs for s in d},
        key=["static", "low-speed", "high-speed"].index
        if all(
            s in ("static", "low-speed", "high-speed")
            for rs in runs.values()
            for d in rs
            for s in d
        )
        else str,
    )
    fig, axes = plt.subplots(2, len(scenarios), figsize=(5 * len(scenarios), 7), squeeze=False)
    for j, sc in enumerate(scenarios):
        for method, rs in runs.items():
            steps = sorted({s for d in rs for s in d.get(sc, {})})
            if not steps:
                continue
            ret = np.array([[d.get(sc, {}).get(s, (np.nan, np.nan))[0] for s in steps] for d in rs])
            suc = np.array([[d.get(sc, {}).get(s, (np.nan, np.nan))[1] for s in steps] for d in rs])
            x = np.array(steps)
            for row, vals, scale in ((0, ret, 1.0), (1, suc, 100.0)):
                m, lo, hi = _band(vals * scale)
                if row == 1:  # a success rate stays within 0-100 %
                    lo, hi = np.clip(lo, 0.0, 100.0), np.clip(hi, 0.0, 100.0)
                ax = axes[row, j]
                ax.plot(x, m, label=f"{method} ({len(rs)} seed{'s' if len(rs) > 1 else ''})")
                ax.fill_between(x, lo, hi, alpha=0.2)
        axes[0, j].set_title(sc)
        axes[0, j].set_ylabel("evaluation return")
        axes[1, j].set_ylabel("evaluation success (%)")
        axes[1, j].set_xlabel("environment steps")
        axes[0, j].legend(fontsize=8)
    fig.suptitle("periodic evaluation on the train-eval seeds: mean over training seeds, "
                 "band = 95 % t-interval of the mean", fontsize=9)  # fmt: skip
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    stem = out.with_suffix("")
    save_figure(fig, stem)
    plt.close(fig)
    return stem.with_suffix(".png")


def register_plot(sp):  # type: ignore[no-untyped-def]
    sp.add_argument("what", choices=["curves"], help="curves: training curves (Fig. 5 style)")
    sp.add_argument("folders", nargs="+", help="training folders written by auvctl train")
    sp.add_argument("--out", default="fig5_curves.png", help="figure file (.png; .pdf beside it)")
    return _run


def _run(args) -> int:  # type: ignore[no-untyped-def]
    png = plot_curves([Path(f) for f in args.folders], Path(args.out))
    print(f"plot: wrote {png} and {png.with_suffix('.pdf')}")
    return 0
