"""episodes.csv does not depend on which SIMD kernels numpy, OpenBLAS and numba pick.

A second machine is not needed to show it: the same small compare runs twice in
subprocesses, once as the machine is and once with every dispatch that can be changed
from outside turned to an older or generic kernel family, and the two files must be the
same bytes (docs/evaluation.md, "Reproducibility across machines").
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from auvctl.evaluation.reproducibility import compare_episode_files

# every method that needs no weights, and the learned ones whose decisions take different
# paths (HDAO: compiled two-level decision; C-APF-TD3: numpy MLP, tanh, LQR autopilots)
METHODS = "apf,rmpc,capf-td3,hdao"


def dispatch_changes() -> dict[str, str]:
    """Environment that moves numpy, OpenBLAS and numba onto other kernels than the default:
    numpy without its dispatched SIMD targets (AVX-512, AVX2/FMA3, or the ARM extensions the
    CPU has), OpenBLAS's oldest kernels of the architecture, numba for a generic CPU."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    env = {"NUMBA_CPU_NAME": "generic"}
    active = [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]
    if active:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(active)
    machine = platform.machine()
    if machine in ("x86_64", "AMD64"):
        env["OPENBLAS_CORETYPE"] = "Prescott"
    elif machine in ("aarch64", "arm64"):
        env["OPENBLAS_CORETYPE"] = "ARMV8"
    return env


def _compare(out: Path, extra_env: dict[str, str], methods: str, runs: int) -> None:
    env = {**os.environ, **extra_env}
    for k in ("NPY_DISABLE_CPU_FEATURES", "NUMBA_CPU_NAME"):
        if k not in extra_env:
            env.pop(k, None)
    args = ["compare", "--methods", methods, "--scenarios", "all", "--runs", str(runs),
            "--trajectories", "0", "--no-progress", "--workers", "1",
            "--out", str(out)]  # fmt: skip
    p = subprocess.run(
        [sys.executable, "-m", "auvctl.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=900,
    )
    assert p.returncode == 0, p.stderr[-2000:]


def test_numpy_dispatch_is_changed_by_the_environment():
    """The variation is real: numpy reports its dispatched targets off under it."""
    env = dispatch_changes()
    if "NPY_DISABLE_CPU_FEATURES" not in env:
        pytest.skip("numpy dispatches no SIMD target on this CPU")
    code = (
        "from numpy._core._multiarray_umath import __cpu_features__ as f;"
        f"print(any(f[k] for k in {env['NPY_DISABLE_CPU_FEATURES'].split()!r}))"
    )
    p = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        env={**os.environ, **env},
        timeout=60,
        check=True,
    )
    assert p.stdout.strip() == "False", p.stdout + p.stderr


def _assert_dispatch_independent(tmp_path: Path, methods: str, runs: int) -> None:
    _compare(tmp_path / "default", {}, methods, runs)
    _compare(tmp_path / "changed", dispatch_changes(), methods, runs)
    got, ref = tmp_path / "changed" / "episodes.csv", tmp_path / "default" / "episodes.csv"
    rep = compare_episode_files(got, ref)
    assert rep.identical, f"{rep.text} under {dispatch_changes()}"
    n_methods = len(methods.split(","))
    assert len(ref.read_text().splitlines()) == 1 + n_methods * 3 * runs


@pytest.mark.long
def test_episodes_are_byte_identical_under_other_simd_kernels(tmp_path):
    """One episode per method and scenario (the slow test below plays ten of every method)."""
    _assert_dispatch_independent(tmp_path, METHODS, runs=1)


@pytest.mark.slow
def test_every_method_is_byte_identical_under_other_simd_kernels(tmp_path):
    """Every registered method with its shipped weights, 10 episodes per scenario."""
    from auvctl.evaluation.registry import available_methods

    _assert_dispatch_independent(tmp_path, ",".join(available_methods()), runs=10)
