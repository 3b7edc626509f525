"""Seed ranges: disjoint in fact, and the sealed confirmatory range reachable only through
auvctl confirm."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from auvctl.evaluation.seed_ranges import (
    HELDOUT_SEED,
    MAX_CLI_SEED,
    RANGES,
    ROBUSTNESS_SEED,
    SEALED_MIN,
    TUNE_EVAL_BASE,
)
from auvctl.seeds import episode_seed

ROOT = Path(__file__).resolve().parents[1]
SCEN = ("static", "low-speed", "high-speed")
N = 300  # episodes per scenario checked per range


def _draw(purpose: str, base: int) -> set[int]:
    return {episode_seed(purpose, base, s, i) for s in SCEN for i in range(N)}


def test_the_documented_ranges_training_and_confirm_never_share_a_seed():
    from auvctl.evaluation.protocol import condition_seed, sealed_seed

    ranges = {f"{p}:{b}": _draw(p, b) for p, b, _ in RANGES}
    ranges |= {f"train:{s}": _draw("train", s) for s in range(0, 30)}  # shipped and tuning
    sealed = sealed_seed("c", "w", "p")
    ranges["confirm"] = _draw("compare", sealed)
    ranges["confirm held-out"] = _draw("compare", condition_seed(sealed, "strong-current"))
    seen: dict[int, str] = {}
    for name, seeds in ranges.items():
        assert len(seeds) == len(SCEN) * N, f"{name} repeats a seed"
        for s in seeds:
            assert s not in seen, f"{name} and {seen[s]} share seed {s}"
            seen[s] = name


def test_the_constants_are_the_ones_the_commands_use():
    from auvctl.evaluation.conditions import HELDOUT_SEED as held
    from auvctl.evaluation.robustness import ROBUSTNESS_SEED as rob

    assert (held, rob) == (HELDOUT_SEED, ROBUSTNESS_SEED)
    assert ("train-eval", TUNE_EVAL_BASE) != ("train-eval", 0)  # tune-eval is not ship's
    assert "TUNE_EVAL_BASE" in (ROOT / "evaluation" / "tune.py").read_text()


def test_sealed_seeds_lie_above_every_seed_a_command_line_accepts():
    from auvctl.evaluation.protocol import condition_seed, sealed_seed

    for i in range(50):
        s = sealed_seed(f"c{i}", "w", "p")
        assert s >= SEALED_MIN > MAX_CLI_SEED
        assert condition_seed(s, "cmems-scs") >= SEALED_MIN


@pytest.mark.parametrize("command", ["compare", "robustness"])
def test_no_command_line_takes_a_sealed_base_seed(command, tmp_path, capsys):
    from auvctl.cli import main

    with pytest.raises(SystemExit) as stop:
        main([command, "--seed", str(SEALED_MIN), "--out", str(tmp_path / "o")])
    assert stop.value.code == 2 and "below 2^32" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def _callers(name: str) -> list[str]:
    """Source files (outside tests) that call ``name``."""
    pat = re.compile(rf"\b{re.escape(name)}\(")
    out = []
    for folder in ("src", "baselines", "hdao", "evaluation", "scripts"):
        for f in sorted((ROOT / folder).rglob("*.py")):
            if pat.search(f.read_text()):
                out.append(f.relative_to(ROOT).as_posix())
    return out


def test_only_confirm_derives_the_sealed_seeds():
    where = {"evaluation/protocol.py", "evaluation/confirm.py"}  # defined, and used
    for name in ("sealed_seed", "sealed_inputs", "condition_seed"):
        assert set(_callers(name)) <= where, name
    assert "evaluation/confirm.py" in _callers("condition_seed")


def test_training_tuning_and_ship_draw_only_their_own_purposes():
    for f, allowed in (
        ("hdao/trainer.py", {"train", "train-eval"}),
        ("baselines/capf_td3/train.py", {"train", "train-eval"}),
        ("evaluation/ship.py", {"train-eval"}),
        ("evaluation/tune.py", {"train-eval"}),
    ):
        text = (ROOT / f).read_text()
        used = set(re.findall(r'episode_seed\(\s*"([a-z-]+)"', text))
        assert used and used <= allowed, (f, used)
