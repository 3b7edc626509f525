"""auvctl leaderboard BASE RUN...: a user's runs ranked with the base methods."""

import csv

from conftest import assert_user_error

from auvctl.cli import main


def _compare(out, methods, seed=5, runs=2):
    args = ["compare", "--methods", methods, "--scenarios", "static", "--runs", str(runs),
            "--seed", str(seed), "--trajectories", "0", "--no-progress"]  # fmt: skip
    args += ["--out", str(out)]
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


def test_other_episodes_are_refused(tmp_path):
    base, other = tmp_path / "base", tmp_path / "other"
    _compare(base, "apf")
    _compare(other, "apf", seed=6)
    assert_user_error(["leaderboard", str(base), str(other)], tmp_path, match="base_seed differs")
    assert_user_error(["leaderboard", str(base), str(tmp_path / "none")], tmp_path,
                      match="not a compare folder")  # fmt: skip
