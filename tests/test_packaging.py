"""The folders outside src/ install as subpackages of auvctl, in editable and regular installs."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SUBPACKAGES = [
    "auvctl.baselines.rmpc",
    "auvctl.baselines.capf_td3",
    "auvctl.baselines.apf",
    "auvctl.hdao",
    "auvctl.evaluation",
    "auvctl.model",
    "auvctl.sim",
    "auvctl.world",
    "auvctl.env",
    "auvctl.control",
    "auvctl.training",
    "auvctl.commands",
]
CHECK = (
    "import importlib, importlib.util, sys\n"
    f"for m in {SUBPACKAGES!r}: importlib.import_module(m)\n"
    "bad = [m for m in ('baselines', 'evaluation', 'hdao') if importlib.util.find_spec(m)]\n"
    "assert not bad, bad\n"
    "from auvctl.world.currents import scs_sample_path\n"
    "assert scs_sample_path().exists(), scs_sample_path()  # package data shipped\n"
    "import auvctl, pathlib\n"
    "print(pathlib.Path(auvctl.__file__).resolve())\n"
)


def test_current_install_imports_subpackages(tmp_path):
    p = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 0, p.stderr


def test_regular_install_imports_subpackages(tmp_path):
    target = tmp_path / "site"
    p = subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--target",
            str(target),
            str(ROOT),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    if p.returncode != 0:
        pytest.fail(p.stderr[-2000:])
    assert not (target / "baselines").exists() and not (target / "evaluation").exists()
    env = dict(os.environ, PYTHONPATH=str(target))
    p = subprocess.run(
        [sys.executable, "-c", CHECK], capture_output=True, text=True, cwd=tmp_path, env=env
    )
    assert p.returncode == 0, p.stderr
    assert str(target) in p.stdout  # the copy in the regular install, not the source tree


def test_py_typed_is_shipped():
    assert (ROOT / "src" / "auvctl" / "py.typed").exists()


NO_TORCH = """
import importlib.abc, sys

class Absent(importlib.abc.MetaPathFinder):  # as if the train extra were not installed
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3"):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)

sys.meta_path.insert(0, Absent())
from auvctl.cli import main
sys.exit(main(sys.argv[1:]))
"""


def test_compare_runs_without_the_train_extra(tmp_path):
    args = ["compare", "--methods", "apf,hdao,ppo,capf-td3", "--scenarios", "static", "--runs",
            "1", "--workers", "1", "--trajectories", "0", "--no-progress"]  # fmt: skip
    args += ["--out", str(tmp_path / "o")]
    p = subprocess.run([sys.executable, "-c", NO_TORCH, *args], capture_output=True, text=True,
                       cwd=tmp_path, timeout=300)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    assert "4 episodes run" in p.stdout
    p = subprocess.run([sys.executable, "-c", NO_TORCH, "train", "ppo", "--steps", "10"],
                       capture_output=True, text=True, cwd=tmp_path, timeout=120)  # fmt: skip
    assert p.returncode == 2 and "pip install 'auvctl[train]'" in p.stderr
    assert "Traceback" not in p.stderr
