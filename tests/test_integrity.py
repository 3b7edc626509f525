"""episodes.csv and its folder: edited, duplicated, foreign or torn rows and concurrent
compares never reach a table (docs/evaluation.md, "What is verified")."""

import csv
import os
import signal
import subprocess
import sys
import time

import pytest

from auvctl.evaluation.compare import CompareSettings, run_compare
from auvctl.evaluation.report import load_episodes, write_report


def _compare(out, runs=3):
    s = CompareSettings(["static"], ["apf"], runs=runs, out=out, workers=1, progress=False)
    run_compare(s, log=lambda m: None)
    return out / "episodes.csv"


def _lines(path):
    return path.read_text().splitlines(keepends=True)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "run"
    return _compare(out).read_bytes()


def test_an_edited_row_is_dropped_by_report_and_rerun_by_compare(tmp_path, reference, capsys):
    ep = tmp_path / "run" / "episodes.csv"
    _compare(tmp_path / "run")
    lines = _lines(ep)
    lines[1] = lines[1].replace(",success,,1,", ",timeout,,0,", 1)  # checksum kept: now wrong
    ep.write_text("".join(lines))
    rows = load_episodes(tmp_path / "run")
    err = capsys.readouterr().err
    assert len(rows) == 2 and "line 2: checksum does not match (edited or corrupted)" in err
    log = []
    run_compare(CompareSettings(["static"], ["apf"], runs=3, out=tmp_path / "run", workers=1,
                                progress=False), log=log.append)  # fmt: skip
    assert any("checksum does not match" in m for m in log)
    assert ep.read_bytes() == reference  # the edited episode was run again


def test_duplicate_foreign_and_torn_rows_are_dropped(tmp_path, capsys):
    ep = _compare(tmp_path / "run")
    lines = _lines(ep)
    head = lines[0].strip().split(",")
    row = next(csv.reader([lines[1]]))
    row[head.index("run")] = "999"
    from auvctl.evaluation.episodes import row_checksum

    row[-1] = row_checksum(row[:-1])  # a correctly signed row for a run this compare never had
    ep.write_text("".join([*lines, lines[2], ",".join(row) + "\n", lines[3][:25]]))
    summary = write_report(tmp_path / "run")["summary"]
    err = capsys.readouterr().err
    assert "a second row for apf static 1" in err
    assert "run 999 is outside this comparison's 0..3" in err
    assert "incomplete last line" in err
    assert [r["n"] for r in summary] == [3]


def test_run_json_is_written_atomically(tmp_path):
    _compare(tmp_path / "run")
    assert not list((tmp_path / "run").glob("*.tmp"))


def test_a_second_compare_into_the_same_folder_is_refused(tmp_path):
    out = tmp_path / "run"

    def cmd(runs):
        return [sys.executable, "-m", "auvctl.cli", "compare", "--methods", "apf",
                "--scenarios", "static", "--runs", str(runs), "--workers", "1",
                "--no-progress", "--out", str(out)]  # fmt: skip

    args = cmd(200)
    first = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        ep = out / "episodes.csv"
        for _ in range(600):  # until the first compare has written rows
            if ep.exists() and len(_lines(ep)) > 3:
                break
            time.sleep(0.1)
        second = subprocess.run(args, capture_output=True, text=True, timeout=120)
        assert second.returncode == 2, second.stderr
        lines = [ln for ln in second.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and f"in use by another auvctl compare (PID {first.pid})" in lines[0]
    finally:
        first.send_signal(signal.SIGINT)
        first.wait(timeout=60)
    rows = list(csv.DictReader(ep.open()))
    assert len({r["run"] for r in rows}) == len(rows)  # nothing interleaved or lost
    # the lock went with its holder: resuming now works
    done = subprocess.run(cmd(len(rows) + 1), capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert len(list(csv.DictReader(ep.open()))) == len(rows) + 1
    assert os.path.exists(out / ".compare.lock")


def _children(pid):
    """Every live descendant of ``pid`` (from /proc)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    parts = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if parts[0] != "Z":
                parent[int(d)] = int(parts[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for c, pp in parent.items():
            if pp == p and c not in out:
                out.add(c)
                todo.append(c)
    return out


def _alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_workers_die_with_a_killed_compare(tmp_path):
    out = tmp_path / "run"
    args = [sys.executable, "-m", "auvctl.cli", "compare", "--methods", "apf", "--scenarios",
            "static", "--runs", "200", "--workers", "2", "--no-progress",
            "--out", str(out)]  # fmt: skip
    p = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ep = out / "episodes.csv"
    for _ in range(900):
        if ep.exists() and len(_lines(ep)) > 3:
            break
        time.sleep(0.1)
    kids = _children(p.pid)
    assert len(kids) >= 2, kids  # the forkserver and its workers
    p.kill()
    p.wait()
    deadline = time.time() + 20
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)], "workers outlived their compare"
