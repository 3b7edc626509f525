"""Forged, relabelled or mixed rows, planted links, bad names and hung workers
(docs/evaluation.md, "What is verified")."""

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import assert_user_error

from auvctl.errors import UserError
from auvctl.evaluation.compare import CompareSettings, check_metric_definitions, run_compare
from auvctl.evaluation.episodes import row_checksum
from auvctl.evaluation.registry import resolve
from auvctl.evaluation.report import load_episodes, write_report
from auvctl.world.scenarios import get_scenario

TESTS = Path(__file__).parent


def _settings(out, runs=2, **kw):
    return CompareSettings(["static"], ["apf"], runs=runs, out=out, progress=False,
                           trajectory_runs=0, **{"workers": 1, **kw})  # fmt: skip


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    run_compare(_settings(out), log=lambda m: None)
    return out


@pytest.fixture
def run(reference, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(reference, out)
    return out


def _forge(folder, edit):
    """Apply ``edit(head, rows)`` to episodes.csv's rows and re-sign every row."""
    ep = folder / "episodes.csv"
    lines = list(csv.reader(ep.read_text().splitlines()))
    head, rows = lines[0], lines[1:]
    rows = edit(head, rows)
    for r in rows:
        r[-1] = row_checksum(r[:-1])
    ep.write_text("\n".join(",".join(r) for r in [head, *rows]) + "\n")


def _set(col, value, row=0):
    def edit(head, rows):
        rows[row][head.index(col)] = value
        return rows

    return edit


@pytest.mark.parametrize(
    "col,value,match",
    [
        ("method", "rmpc", "of a method its run.json does not list"),
        ("method", "=HYPERLINK(1)", "method name '=HYPERLINK(1)' is not allowed"),
        ("config_hash", "0123456789abcdef", "was made with other options"),
        ("seed", "7", "has seed 7, not run 0's"),
    ],
)
def test_report_and_compare_refuse_rows_that_contradict_run_json(run, col, value, match):
    _forge(run, _set(col, value))
    with pytest.raises(UserError, match=re.escape(match)):
        load_episodes(run)
    with pytest.raises(UserError, match=re.escape(match)):
        run_compare(_settings(run), log=lambda m: None)


def test_a_relabelled_run_is_refused(run):
    def relabel(head, rows):  # run 0's row labelled run 1, run 1's removed
        rows[0][head.index("run")] = "1"
        return [rows[0]]

    _forge(run, relabel)
    with pytest.raises(UserError, match=r"has seed .* not run 1's"):
        write_report(run)


def test_a_duplicate_written_01_is_a_duplicate(run, capsys):
    def dup(head, rows):
        extra = list(rows[1])
        extra[head.index("run")] = "01"
        return [*rows, extra]

    _forge(run, dup)
    rows = load_episodes(run)
    assert "a second row for apf static 1" in capsys.readouterr().err
    assert sorted(r["run"] for r in rows) == [0, 1]


def test_a_planted_lock_link_is_not_followed(run, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (run / ".compare.lock").unlink()
    (run / ".compare.lock").symlink_to(victim)
    with pytest.raises(UserError, match="symbolic link"):
        run_compare(_settings(run), log=lambda m: None)
    assert victim.read_text() == "precious"


def test_report_writes_nothing_through_links(run, tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (run / "summary.csv").unlink()
    (run / "summary.csv").symlink_to(victim)
    with pytest.raises(UserError, match=r"summary\.csv is a symbolic link"):
        write_report(run)
    assert victim.read_text() == "precious"


def test_refused_before_running_leaves_nothing(tmp_path):
    out = tmp_path / "new"
    with pytest.raises(UserError, match="holds no comparison to resume"):
        run_compare(_settings(out, resume=True), log=lambda m: None)
    assert not out.exists()
    bad = _settings(out, method_options={"apf": {"no_such_option": 1}})
    with pytest.raises(UserError, match="--method-option for apf"):
        run_compare(bad, log=lambda m: None)
    assert not out.exists()


@pytest.mark.parametrize("name", ["../../escape", "+cmd|' /C calc'!A0", "@SUM(1+1)", "A", ""])
def test_method_names_outside_the_pattern_are_refused(name):
    with pytest.raises(ValueError, match="is not allowed"):
        resolve(name)


def test_every_builtin_name_matches_the_pattern():
    from auvctl.evaluation.episodes import METHOD_NAME
    from auvctl.evaluation.registry import available_methods, seed_methods

    names = [*available_methods(), *seed_methods(), "hdao-seed2+shield"]
    assert "hdao+shield" in names
    assert all(METHOD_NAME.fullmatch(n) for n in names), names


def test_a_sidecar_may_not_change_how_peak_cti_is_scored():
    cti = {"k1": 50, "k2": 0, "k3": 0.1, "rho_safe": 0, "rho_max": 0.05}
    with pytest.raises(UserError, match=r"env\.risk_config\.cti"):
        check_metric_definitions("ppo", [get_scenario("static")], {"risk_config": {"cti": cti}})
    check_metric_definitions("hdao-dcpa", [get_scenario("static")], {"risk": "dcpa"})


def test_a_hung_episode_is_rerun_once_then_a_controller_error(tmp_path, monkeypatch):
    from auvctl.evaluation import registry

    monkeypatch.setattr(
        registry, "_entry_points", lambda: {"sleepy": "fake_controllers:make_sleepy"}
    )
    monkeypatch.setenv("AUVCTL_EPISODE_DEADLINE_S", "0.5")
    s = CompareSettings(["static"], ["sleepy"], runs=1, out=tmp_path / "o", progress=False,
                        workers=1, trajectory_runs=0)  # fmt: skip
    t0 = time.monotonic()
    run_compare(s, log=lambda m: None)
    assert time.monotonic() - t0 < 60
    (row,) = load_episodes(tmp_path / "o")
    assert row["outcome"] == "controller_error" and "deadline, twice" in row["reason"]


def _compare_proc(out, deadline="600"):
    code = (
        "import sys; from auvctl.evaluation import registry; "
        "registry._entry_points = lambda: {'sleepy': 'fake_controllers:make_sleepy'}; "
        "from auvctl.cli import main; sys.exit(main(sys.argv[1:]))"
    )
    env = {**os.environ, "PYTHONPATH": f"{TESTS}{os.pathsep}{os.environ.get('PYTHONPATH', '')}",
           "AUVCTL_EPISODE_DEADLINE_S": deadline}  # fmt: skip
    args = ["compare", "--methods", "sleepy,apf", "--scenarios", "static", "--runs", "2",
            "--workers", "2", "--no-progress", "--trajectories", "0",
            "--out", str(out)]  # fmt: skip
    return subprocess.Popen([sys.executable, "-c", code, *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip


def _workers(pid, timeout=120.0):
    """PIDs of the worker processes under ``pid`` (children of its forkserver)."""
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        kids = _children(pid)
        grand = [g for k in kids for g in _children(k)]
        if len(grand) >= 2:
            return grand
        time.sleep(0.5)
    raise AssertionError("no workers started")


def _children(pid):
    out = []
    for t in Path(f"/proc/{pid}/task").glob("*"):
        try:
            out += [int(c) for c in (t / "children").read_text().split()]
        except OSError:
            pass
    return out


@pytest.mark.slow
def test_kill_9_of_a_worker_is_one_line(tmp_path):
    p = _compare_proc(tmp_path / "o")
    w = _workers(p.pid)
    time.sleep(3.0)
    os.kill(w[0], signal.SIGKILL)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 2, err
    assert "Traceback" not in err and "died" in err and "rerun the same command" in err, err


@pytest.mark.slow
def test_ctrl_c_ends_promptly_with_a_stopped_worker(tmp_path):
    p = _compare_proc(tmp_path / "o")
    w = _workers(p.pid)
    time.sleep(3.0)
    for pid in w:
        os.kill(pid, signal.SIGSTOP)
    t0 = time.monotonic()
    p.send_signal(signal.SIGINT)
    p.communicate(timeout=60)
    assert time.monotonic() - t0 < 10.0
    for pid in w:
        assert not Path(f"/proc/{pid}").exists() or "zombie" in Path(
            f"/proc/{pid}/status").read_text()  # fmt: skip


@pytest.mark.slow
def test_a_stopped_worker_is_killed_at_the_deadline(tmp_path):
    p = _compare_proc(tmp_path / "o", deadline="20")
    _, err = p.communicate(timeout=400)
    assert p.returncode == 0, err
    rows = {(r["method"], r["run"]): r for r in load_episodes(tmp_path / "o")}
    assert len(rows) == 4
    assert rows[("sleepy", 0)]["outcome"] == "controller_error"
    assert rows[("apf", 0)]["outcome"] != "controller_error"


def test_expect_and_readme_are_checked_before_anything_runs(tmp_path):
    (tmp_path / "run.json").write_text("{}")
    out = tmp_path / "o"
    base = ["compare", "--methods", "apf", "--scenarios", "static", "--runs", "1", "--out",
            str(out)]  # fmt: skip
    assert_user_error([*base, "--expect", str(tmp_path / "run.json")], tmp_path, "columns differ")
    assert_user_error([*base, "--expect", str(tmp_path / "nope.csv")], tmp_path, "no such file")
    assert not out.exists()
    assert_user_error(["report", str(tmp_path), "--readme", "/nonexistent.md"], tmp_path,
                      "--readme /nonexistent.md")  # fmt: skip
    assert json.loads((tmp_path / "run.json").read_text()) == {}


def test_the_leaderboard_verifies_a_submission_by_replay(tmp_path, monkeypatch):
    from auvctl.evaluation import registry
    from auvctl.evaluation.leaderboard import leaderboard

    base, mine = tmp_path / "base", tmp_path / "mine"
    run_compare(_settings(base, workers=1), log=lambda m: None)
    monkeypatch.setattr(
        registry, "_entry_points", lambda: {"seeker": "fake_controllers:make_straight"}
    )
    s = CompareSettings(["static"], ["seeker"], runs=2, out=mine, progress=False, workers=1,
                        trajectory_runs=0)  # fmt: skip
    run_compare(s, log=lambda m: None)
    table, _ = leaderboard(base, [mine])
    assert {t["method"]: t["verified"] for t in table} == {
        "apf": "base",
        "seeker": "replayed 2 of 2",
    }
    _forge(mine, _set("time_s", "30.0"))  # re-signed: the checksum passes
    with pytest.raises(UserError, match=r"does not replay: time_s 30\.0 in the row"):
        leaderboard(base, [mine])
    monkeypatch.setattr(registry, "_entry_points", lambda: {})  # not buildable here
    _forge(mine, _set("time_s", "31.0"))
    table, _ = leaderboard(base, [mine])
    assert {t["method"]: t["verified"] for t in table}["seeker"].startswith("unverified")


def test_a_full_disk_at_the_final_rewrite_is_one_line_and_leaves_no_tmp(tmp_path, monkeypatch):
    import errno

    from auvctl.evaluation import episodes

    path = tmp_path / "episodes.csv"
    path.write_text("before\n")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(episodes.os, "fsync", full)
    with pytest.raises(UserError, match="No space left on device"):
        episodes.write_text_atomic(path, "after\n")
    assert path.read_text() == "before\n" and not list(tmp_path.glob("*.tmp"))
