"""Seed ranges: disjoint by construction and in fact; the confirmatory range reachable only
through auvctl confirm."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from auvctl.seeds import PURPOSES, RANGES, episode_seed

ROOT = Path(__file__).resolve().parents[1]
SCEN = ("static", "low-speed", "high-speed")
N = 300  # episodes per scenario checked per range


def _draw(purpose: str, base: int) -> set[int]:
    return {episode_seed(purpose, base, s, i) for s in SCEN for i in range(N)}


def test_the_documented_ranges_and_training_and_confirm_never_share_a_seed():
    from auvctl.evaluation.protocol import sealed_seed

    ranges = {f"{p}:{b}": _draw(p, b) for p, b, _ in RANGES}
    ranges |= {f"train:{s}": _draw("train", s) for s in range(0, 30)}  # shipped and tuning
    ranges["confirm"] = _draw("confirm", sealed_seed("c", "w", "p"))
    seen: dict[int, str] = {}
    for name, seeds in ranges.items():
        assert len(seeds) == len(SCEN) * N, f"{name} repeats a seed"
        for s in seeds:
            assert s not in seen, f"{name} and {seen[s]} share seed {s}"
            seen[s] = name
    assert {p for p, _, _ in RANGES} | {"train", "confirm"} == set(PURPOSES)


def test_the_tune_eval_range_is_not_ships_or_compares():
    assert episode_seed("tune-eval", 0, "static", 0) != episode_seed("train-eval", 0, "static", 0)
    assert episode_seed("tune-eval", 0, "static", 0) != episode_seed("compare", 0, "static", 0)


@pytest.mark.parametrize("bad", [True, -1])
def test_a_seed_is_a_non_negative_integer(bad):
    with pytest.raises(ValueError):
        episode_seed("compare", bad, "static", 0)


def _calls(purpose: str) -> list[str]:
    """Source files (outside tests) that name the seed purpose ``purpose``."""
    pat = re.compile(rf"""(purpose\s*=\s*|episode_seed\(\s*)["']{re.escape(purpose)}["']""")
    out = []
    for folder in ("src", "baselines", "hdao", "evaluation", "scripts"):
        for f in sorted((ROOT / folder).rglob("*.py")):
            if pat.search(f.read_text()):
                out.append(f.relative_to(ROOT).as_posix())
    return out


def test_only_the_confirmatory_protocol_names_the_confirm_purpose():
    """Training, tuning, ship, compare's command line and every script can never reach the
    sealed range: the purpose is named only where it is defined and where confirm runs."""
    assert _calls("confirm") == ["evaluation/confirm.py"]
    assert "evaluation/compare.py" in _calls("compare")  # the pattern finds a real use


def test_compare_has_no_option_that_reaches_the_confirm_purpose():
    from auvctl.cli import build_parser

    parser, _ = build_parser()
    text = " ".join(
        a.option_strings[0]
        for a in parser._subparsers._group_actions[0].choices["compare"]._actions
        if a.option_strings
    )
    assert "purpose" not in text


def test_training_tuning_and_ship_draw_only_their_own_purposes():
    for f, allowed in (
        ("hdao/trainer.py", {"train", "train-eval"}),
        ("baselines/capf_td3/train.py", {"train", "train-eval"}),
        ("evaluation/ship.py", {"train-eval"}),
        ("evaluation/tune.py", {"tune-eval"}),
    ):
        text = (ROOT / f).read_text()
        used = set(re.findall(r'episode_seed\(\s*"([a-z-]+)"', text))
        assert used and used <= allowed, (f, used)


def test_make_heldout_uses_one_documented_seed_per_condition():
    from auvctl.evaluation.conditions import CONDITIONS
    from auvctl.seeds import HELDOUT_SEEDS

    line = next(ln for ln in (ROOT / "Makefile").read_text().splitlines()
                if ln.startswith("HELDOUT ") or ln.startswith("HELDOUT  "))  # fmt: skip
    pairs = dict(p.split(":") for p in line.split(":=", 1)[1].split())
    assert {c: int(s) for c, s in pairs.items()} == HELDOUT_SEEDS
    assert set(HELDOUT_SEEDS) <= set(CONDITIONS)
    assert len(set(HELDOUT_SEEDS.values())) == len(HELDOUT_SEEDS)
