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


def pytest_report_header(config):
    return f"AUVCTL_CACHE_DIR={os.environ.get('AUVCTL_CACHE_DIR', '(default)')}"


def assert_user_error(args, cwd, match=None):
    """Run ``auvctl ARGS``: exit code 2 and exactly one error line, no traceback."""
    p = subprocess.run(
        [sys.executable, "-m", "auvctl.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=cwd,
    )
    assert p.returncode == 2, p.stderr

    # warnings about the machine ("auvctl: no C compiler ...") may come before the error
    def warning(ln: str) -> bool:
        return ln.startswith("auvctl: ") and not ln.startswith("auvctl: error")

    lines = [ln for ln in p.stderr.splitlines() if ln.strip() and not warning(ln)]
    assert len(lines) == 1, p.stderr
    assert "Traceback" not in p.stderr and "error" in lines[0], p.stderr
    if match is not None:
        assert match in lines[0], lines[0]
