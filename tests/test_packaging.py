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


def test_the_weights_lookup_prefers_the_variable_then_the_install_then_the_clone(
    tmp_path, monkeypatch
):
    from auvctl.training.models import missing_weights, models_dir

    clone = tmp_path / "clone"
    package = clone / "src" / "auvctl"
    package.mkdir(parents=True)
    monkeypatch.delenv("AUVCTL_MODELS", raising=False)
    assert models_dir(package) == clone / "models"  # an editable install: the clone's
    (package / "models").mkdir()
    assert models_dir(package) == package / "models"  # a wheel: the package's own
    monkeypatch.setenv("AUVCTL_MODELS", str(tmp_path / "mine"))
    assert models_dir(package) == tmp_path / "mine"
    line = missing_weights("hdao", tmp_path / "x" / "policy")
    assert "\n" not in line and "AUVCTL_MODELS" in line and "auvctl train hdao" in line


def test_the_wheel_ships_every_chosen_policy():
    """pyproject's package data names every method's policy files (not seeds, curves) and
    the weights' citable version."""
    import tomllib

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert data["package-dir"]["auvctl.models"] == "models"
    globs = data["package-data"]["auvctl.models"]
    shipped = {p.relative_to(ROOT / "models") for g in globs for p in (ROOT / "models").glob(g)}
    for method in (ROOT / "models").iterdir():
        if method.is_dir():
            assert {Path(method.name) / f"policy.{e}" for e in ("json", "safetensors")} <= shipped
    assert Path("VERSION") in shipped


@pytest.mark.slow
def test_a_wheel_in_a_fresh_venv_compares_with_the_shipped_weights(tmp_path):
    """python -m build makes a wheel and an sdist; the wheel, installed in a new venv (no
    system site-packages, no train extra) away from the clone, runs hdao on its weights."""
    pytest.importorskip("build")
    dist = tmp_path / "dist"
    p = subprocess.run([sys.executable, "-m", "build", "--no-isolation", "--outdir", str(dist),
                        str(ROOT)], capture_output=True, text=True, timeout=600)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    wheels, sdists = list(dist.glob("*.whl")), list(dist.glob("*.tar.gz"))
    assert len(wheels) == 1 and len(sdists) == 1
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    env = {k: v for k, v in os.environ.items() if k not in ("AUVCTL_MODELS", "PYTHONPATH")}
    p = subprocess.run([str(venv / "bin" / "python"), "-m", "pip", "install", "--quiet", "-c",
                        str(ROOT / "constraints.txt"), str(wheels[0])],
                       capture_output=True, text=True, timeout=1200, env=env)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    away = tmp_path / "away"
    away.mkdir()
    args = ["compare", "--methods", "apf,hdao", "--runs", "2", "--scenarios", "static",
            "--seed", "5", "--workers", "1", "--trajectories", "0", "--no-progress",
            "--out", str(away / "o")]  # fmt: skip
    p = subprocess.run([str(venv / "bin" / "auvctl"), *args], capture_output=True, text=True,
                       cwd=away, env=env, timeout=1200)  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    assert "4 episodes run" in p.stdout and "unavailable" not in p.stdout + p.stderr
    p = subprocess.run([str(venv / "bin" / "auvctl"), "models"], capture_output=True,
                       text=True, cwd=away, env=env, timeout=300)  # fmt: skip
    version = (ROOT / "models" / "VERSION").read_text().strip()
    assert p.returncode == 0 and f"weights version {version}" in p.stdout, p.stdout + p.stderr
