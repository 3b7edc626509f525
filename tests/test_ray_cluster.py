"""compare --executor ray --ray-address: a real (one-machine) Ray cluster gives the same
episodes as the local process pool.  Slow (starts a Ray head node): `make test-all`."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray")
PORT = "6391"


@pytest.mark.slow
def test_compare_on_a_ray_cluster_is_byte_identical(tmp_path):
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.exists() and not shutil.which("ray"):
        pytest.skip("the ray command is not installed")
    ray = str(ray_bin if ray_bin.exists() else shutil.which("ray"))
    subprocess.run([ray, "start", "--head", "--port", PORT, "--num-cpus", "2",
                    "--include-dashboard", "false", "--node-ip-address", "127.0.0.1"],
                   check=True, capture_output=True, timeout=180)  # fmt: skip
    try:
        base = [sys.executable, "-m", "auvctl.cli", "compare", "--methods", "apf", "--scenarios",
                "static", "--runs", "3", "--trajectories", "0", "--no-progress"]  # fmt: skip
        subprocess.run([*base, "--out", str(tmp_path / "pool")], check=True, timeout=300)
        p = subprocess.run([*base, "--executor", "ray", "--ray-address", f"127.0.0.1:{PORT}",
                            "--out", str(tmp_path / "cluster")], capture_output=True,
                           text=True, timeout=300)  # fmt: skip
        if "cannot start or reach Ray" in p.stderr:  # e.g. a head that advertises an
            pytest.skip(p.stderr.strip().splitlines()[-1])  # address this host cannot reach
        assert p.returncode == 0, p.stderr[-2000:]
        a = (tmp_path / "pool" / "episodes.csv").read_bytes()
        b = (tmp_path / "cluster" / "episodes.csv").read_bytes()
        assert a == b
    finally:
        subprocess.run([ray, "stop", "--force"], capture_output=True, timeout=120)
