import os
import subprocess
import sys

import pytest

# keep compiled libraries of a test run in the user's normal cache (fast re-runs);
# tests that need an empty cache use the `fresh_cache` fixture


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVCTL_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


@pytest.fixture(scope="session")
def model():
    from auvctl.model import AUVModel

    return AUVModel()


@pytest.fixture(scope="session")
def neutral_model():
    from auvctl.model import AUVModel, remus100_parameters

    return AUVModel(remus100_parameters(B=299.0))


def pytest_collection_modifyitems(config, items):
    """Tests marked ``long`` go first (a stable sort, the same order on every worker): they
    start early, so no worker is left running one of them while the other idles at the end
    (worksteal hands an idle worker the short tests at the tail of the other's share)."""
    items.sort(key=lambda item: item.get_closest_marker("long") is None)


def pytest_report_header(config):
    return f"AUVCTL_CACHE_DIR={os.environ.get('AUVCTL_CACHE_DIR', '(default)')}"


def assert_user_error(args, cwd, match=None):
    """Run ``auvctl ARGS`` as a user does (a new interpreter): exit code 2 and exactly one
    error line, no traceback."""
    p = subprocess.run(
        [sys.executable, "-m", "auvctl.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )
    _one_error_line(p.returncode, p.stderr, match)


def assert_user_error_here(args, cwd, match=None):
    """:func:`assert_user_error` through ``auvctl.cli.main`` in this process: the same
    contract without an interpreter's start (about 2 s with torch), for the many argument
    checks of one command; a test of the real process keeps :func:`assert_user_error`."""
    import contextlib
    import io

    from auvctl.cli import main

    err, here = io.StringIO(), os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                code = main([str(a) for a in args])
            except SystemExit as exc:  # argparse's refusals
                code = exc.code
    finally:
        os.chdir(here)
    _one_error_line(code, err.getvalue(), match)


def _one_error_line(code, stderr, match):
    assert code == 2, stderr

    # warnings about the machine ("auvctl: no C compiler ...") may come before the error
    def warning(ln: str) -> bool:
        return ln.startswith("auvctl: ") and not ln.startswith("auvctl: error")

    lines = [ln for ln in stderr.splitlines() if ln.strip() and not warning(ln)]
    assert len(lines) == 1, stderr
    assert "Traceback" not in stderr and "error" in lines[0], stderr
    if match is not None:
        assert match in lines[0], lines[0]
