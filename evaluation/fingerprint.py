"""The code fingerprint of a comparison: SHA-256 of the auvctl sources an episode runs
through, so that results made by different code never mix in one folder and a leaderboard
joins only runs of the same plant, worlds and controllers.

It is the same for every way of installing auvctl (an editable checkout, where
``baselines/``, ``hdao/`` and ``evaluation/`` live beside ``src/auvctl``, or ``pip
install .``, where they are inside it): each file counts once, under the package it
belongs to.
"""

from __future__ import annotations

import hashlib
import importlib
from pathlib import Path

#: the packages hashed, each under its own name
PACKAGES = ("auvctl", "auvctl.baselines", "auvctl.hdao", "auvctl.evaluation")
#: the subpackages that an installed ``auvctl`` holds inside it (hashed under their names)
_NESTED = {"baselines", "hdao", "evaluation"}

#: imported by every episode but holding only the version label, which no row depends on
#: (a row's config hash carries this fingerprint instead): a release changes no result
LABEL_ONLY = frozenset({"auvctl/_version.py"})

#: sources that only train, present, export or drive the command line: an episode never
#: imports them (tests/test_evaluation.py plays every kind of method, under the degraded
#: conditions too, to check), so they stay out of the fingerprint: a new table layout, an
#: export format or a trainer change leaves committed episodes comparable. Whatever they
#: feed an episode (seeds, scenario overrides, weights) is recorded in ``run.json`` and in
#: each row's ``config_hash``. Any other module, one added later included, is hashed.
#: Keys: ``package/relative path``.
NOT_IN_EPISODES = frozenset(
    {
        "auvctl/cli.py",
        "auvctl/__main__.py",
        "auvctl/commands/bench.py",
        "auvctl/commands/demo.py",
        "auvctl/commands/models.py",
        "auvctl/commands/params.py",
        "auvctl/commands/scenarios.py",
        "auvctl/commands/simulate.py",
        "auvctl/figures.py",
        "auvctl/training/base.py",
        "auvctl/training/ppo.py",
        "auvctl/training/seeds.py",
        "auvctl.baselines/capf_td3/train.py",
        "auvctl.hdao/bench.py",
        "auvctl.hdao/cli.py",
        "auvctl.hdao/curves.py",
        "auvctl.hdao/trainer.py",
        "auvctl.evaluation/benchfile.py",
        "auvctl.evaluation/blocks.py",
        "auvctl.evaluation/cli.py",
        "auvctl.evaluation/confirm.py",
        "auvctl.evaluation/confirm_archive.py",
        "auvctl.evaluation/confirm_plan.py",
        "auvctl.evaluation/confirm_report.py",
        "auvctl.evaluation/confirm_stats.py",
        "auvctl.evaluation/protocol.py",
        "auvctl.evaluation/search_space.py",
        "auvctl.evaluation/seed_ranges.py",
        "auvctl.evaluation/tune.py",
        "auvctl.evaluation/tuning_history.py",
        "auvctl.evaluation/tuning_ledger.py",
        "auvctl.evaluation/fingerprint.py",
        "auvctl.evaluation/html3d.py",
        "auvctl.evaluation/leaderboard.py",
        "auvctl.evaluation/onnx_export.py",
        "auvctl.evaluation/paper.py",
        "auvctl.evaluation/report.py",
        "auvctl.evaluation/reproduction.py",
        "auvctl.evaluation/robustness.py",
        "auvctl.evaluation/robustness_report.py",
        "auvctl.evaluation/robustness_settings.py",
        "auvctl.evaluation/ship.py",
        "auvctl.evaluation/show.py",
        "auvctl.evaluation/stats.py",
    }
    | LABEL_ONLY
)


def source_files() -> list[tuple[str, Path]]:
    """(key, path) of every source file, each once, in a fixed order."""
    out = []
    for name in PACKAGES:
        for root in importlib.import_module(name).__path__:
            for f in sorted(Path(root).rglob("*.py")):
                rel = f.relative_to(root)
                if name == "auvctl" and rel.parts[0] in _NESTED:
                    continue  # an installed auvctl: hashed under its own package
                out.append((f"{name}/{rel.as_posix()}", f))
    return out


def code_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the sources an episode runs through: all but
    :data:`NOT_IN_EPISODES`."""
    h = hashlib.sha256()
    for key, f in source_files():
        if key in NOT_IN_EPISODES:
            continue
        h.update(key.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


#: the sources outside the episode code that a training runs through (the trainers and
#: the search space that maps a trial's parameters to settings)
TRAINING_FILES = (
    "auvctl/training/base.py",
    "auvctl/training/ppo.py",
    "auvctl.baselines/capf_td3/train.py",
    "auvctl.hdao/cli.py",
    "auvctl.hdao/trainer.py",
    "auvctl.evaluation/search_space.py",
)


def training_fingerprint() -> str:
    """SHA-256 (16 hex digits) of the episode code (:func:`code_fingerprint`) and the
    trainers: two tuning trials with the same value trained and were scored by the same
    code, whatever else (reports, the command line, the tuner's bookkeeping) changed."""
    files = dict(source_files())
    h = hashlib.sha256(code_fingerprint().encode())
    for key in TRAINING_FILES:
        h.update(key.encode())
        h.update(files[key].read_bytes())
    return h.hexdigest()[:16]
