"""scripts/diagnose_hdao.py: the development diagnostics behind docs/training.md's weave rows."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "diagnose_hdao.py"


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=300
    )


def test_weave_and_filter_report_one_line_per_scenario():
    p = _run("weave", "--episodes", "1", "--scenarios", "static")
    assert p.returncode == 0, p.stderr
    line = p.stdout.strip()
    assert line.startswith("static: 1 episodes, heading variation ")
    assert float(line.split("heading variation ")[1].split()[0]) > 0.0
    p = _run("filter", "--episodes", "1", "--scenarios", "static", "--beta", "0.5")
    assert p.returncode == 0, p.stderr
    assert p.stdout.startswith("static: beta 0.5: avoid ")


def test_the_tables_seeds_are_refused():
    for seed in ("2026", "9001", "4242"):
        p = _run("pitch", "--episodes", "1", "--seed", seed)
        assert p.returncode == 2 and "development seeds" in p.stderr
        assert "Traceback" not in p.stderr
