"""auvctl leaderboard BASE RUN...: a user's runs ranked with the base methods."""

import csv

import pytest
from conftest import assert_user_error

from auvctl.cli import main


def _compare(out, methods, seed=5, runs=2):
    args = ["compare", "--methods", methods, "--scenarios", "static", "--runs", str(runs),
            "--seed", str(seed), "--trajectories", "0", "--no-progress"]  # fmt: skip
    args += ["--workers", "1", "--out", str(out)]
    assert main(args) == 0


def test_a_submission_is_ranked_and_tested(tmp_path, monkeypatch):
    from auvctl.evaluation import registry

    base, mine = tmp_path / "base", tmp_path / "mine"
    _compare(base, "apf")
    monkeypatch.setattr(
        registry, "_entry_points", lambda: {"seeker": "fake_controllers:make_straight"}
    )
    _compare(mine, "seeker")
    assert main(["leaderboard", str(base), str(mine), "--out", str(tmp_path / "lb")]) == 0
    rows = list(csv.DictReader((tmp_path / "lb" / "leaderboard.csv").open()))
    assert [r["rank"] for r in rows] == ["1", "2"]
    assert {r["method"] for r in rows} == {"apf", "seeker"}
    md = (tmp_path / "lb" / "leaderboard.md").read_text()
    assert "| seeker | APF | 2 |" in md  # the paired test of the submission


@pytest.mark.long
def test_other_episodes_are_refused(tmp_path):
    base, other = tmp_path / "base", tmp_path / "other"
    _compare(base, "apf")
    _compare(other, "apf", seed=6)
    assert_user_error(["leaderboard", str(base), str(other)], tmp_path, match="base_seed differs")
    assert_user_error(["leaderboard", str(base), str(tmp_path / "none")], tmp_path,
                      match="not a compare folder")  # fmt: skip


@pytest.mark.long
def test_a_shorter_run_is_ranked_on_the_same_prefix_of_the_base(tmp_path, monkeypatch):
    """Runs 0..N-1 are the same episodes whatever --runs is: a run of fewer runs per
    scenario joins on the base's first N; one of more is refused."""
    from auvctl.evaluation import registry

    base, mine, more = tmp_path / "base", tmp_path / "mine", tmp_path / "more"
    _compare(base, "apf", runs=3)
    monkeypatch.setattr(
        registry, "_entry_points", lambda: {"seeker": "fake_controllers:make_straight"}
    )
    _compare(mine, "seeker", runs=2)
    assert main(["leaderboard", str(base), str(mine), "--out", str(tmp_path / "lb")]) == 0
    rows = {r["method"]: r for r in csv.DictReader((tmp_path / "lb" / "leaderboard.csv").open())}
    assert rows["apf"]["episodes"] == rows["seeker"]["episodes"] == "2"
    assert "2 runs per scenario (runs 0..1)" in (tmp_path / "lb" / "leaderboard.md").read_text()
    _compare(more, "seeker", runs=4)
    assert_user_error(["leaderboard", str(base), str(more)], tmp_path, match="runs differ")


def test_a_run_given_twice_is_refused(tmp_path):
    base = tmp_path / "base"
    _compare(base, "apf")
    assert_user_error(["leaderboard", str(base), str(base)], tmp_path, match="given twice")


def test_the_committed_results_were_made_by_this_code():
    """A user's run joins the committed results only with the same code fingerprint, so
    results/ (and every folder in it) must be regenerated when episode code changes."""
    import json
    from pathlib import Path

    from auvctl.evaluation.compare import code_fingerprint

    root = Path(__file__).resolve().parents[1] / "results"
    metas = sorted(m for m in root.glob("**/run.json")
                   if "before" not in m.relative_to(root).parts[:2])  # fmt: skip
    assert metas, "results/ holds no compare folder"
    code = code_fingerprint()
    stale = [str(m.parent.relative_to(root)) for m in metas
             if json.loads(m.read_text())["code_fingerprint"] != code]  # fmt: skip
    fix = "make results; rm -rf results/robustness && make robustness"
    assert not stale, f"made by other code ({fix}): {stale[:5]}"


@pytest.mark.slow
def test_the_committed_tables_have_this_codes_layout(tmp_path):
    """auvctl report on a copy of results/ writes the committed tables' layout and wording
    (every number masked: the figures' last digits may depend on the CPU's rounding), so a
    change to the report's code is not left with stale committed tables.

    Slow (a full report of results/, about a minute): in the default run
    tests/test_reproduction.py::test_report_regenerates_the_committed_results covers the
    same files byte for byte on the CPUs whose results match (x86-64-v3); this masked form
    is for the others (`make test-all`)."""
    import re
    import shutil
    from pathlib import Path

    from auvctl.evaluation.report import write_report

    root = Path(__file__).resolve().parents[1] / "results"
    copy = tmp_path / "results"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("robustness", "*.png", "*.pdf",
                                                               "*.gif"))  # fmt: skip
    write_report(copy)
    mask = lambda text: re.sub(r"\d+(\.\d+)?(e[-+]?\d+)?", "#", text)  # noqa: E731
    for name in ("report.md", "reproduction.md", "table4.tex", "table5.tex", "table6.tex",
                 "table_all.tex"):  # fmt: skip
        assert mask((copy / name).read_text()) == mask((root / name).read_text()), name
