"""compare --executor ray --ray-address: a real (one-machine) Ray cluster gives the same
episodes as the local process pool.  Slow (starts a Ray head node): `make test-all`.

The head node and the driver run with token authentication (``RAY_AUTH_MODE=token`` and
a token of the test's own in ``RAY_AUTH_TOKEN``), as Ray's docs ask of clusters; Ray >=
2.59 turns it on by default for a local head node, and refuses a driver without it."""

import os
import secrets
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("ray")


def _free_port() -> str:
    """A port no other process holds now (tests may run side by side: no fixed port)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return str(s.getsockname()[1])


@pytest.mark.slow
def test_compare_on_a_ray_cluster_is_byte_identical(tmp_path):
    PORT = _free_port()
    ray_bin = Path(sys.executable).with_name("ray")
    if not ray_bin.exists() and not shutil.which("ray"):
        pytest.skip("the ray command is not installed")
    ray = str(ray_bin if ray_bin.exists() else shutil.which("ray"))
    # a token of the test's own, so it needs nothing in ~/.ray (Ray reads RAY_AUTH_TOKEN first)
    env = {**os.environ, "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(16)}
    # the head binds the host's own address: Ray resolves a loopback --ray-address to it
    subprocess.run([ray, "start", "--head", "--port", PORT, "--num-cpus", "2",
                    "--include-dashboard", "false"],
                   check=True, capture_output=True, timeout=180, env=env)  # fmt: skip
    try:
        base = [sys.executable, "-m", "auvctl.cli", "compare", "--methods", "apf", "--scenarios",
                "static", "--runs", "3", "--trajectories", "0", "--no-progress"]  # fmt: skip
        subprocess.run([*base, "--out", str(tmp_path / "pool")], check=True, timeout=300)
        p = subprocess.run([*base, "--executor", "ray", "--ray-address", f"127.0.0.1:{PORT}",
                            "--out", str(tmp_path / "cluster")], capture_output=True,
                           text=True, timeout=300, env=env)  # fmt: skip
        assert p.returncode == 0, p.stderr[-2000:]
        assert "Connected to Ray cluster" in p.stderr  # the cluster, not a private instance
        # a seed sweep through the same address ($RAY_ADDRESS) trains what the pool trains
        tiny = [sys.executable, "-m", "auvctl.cli", "train", "ppo", "--seeds", "0-1",
                "--steps", "1", "--set", "rollout=64", "--set", "envs_per_scenario=1",
                "--set", "eval_episodes=1", "--scenarios", "static"]  # fmt: skip
        subprocess.run([*tiny, "--out", str(tmp_path / "tpool")], check=True, timeout=300)
        t = subprocess.run([*tiny, "--executor", "ray", "--out", str(tmp_path / "tcluster")],
                           capture_output=True, text=True, timeout=300,
                           env={**env, "RAY_ADDRESS": f"127.0.0.1:{PORT}"})  # fmt: skip
        assert t.returncode == 0, t.stderr[-2000:]
        assert "Connected to Ray cluster" in t.stderr
        for s in (0, 1):
            name = f"ppo-seed{s}/policy.safetensors"
            assert (tmp_path / "tpool" / name).read_bytes() == (
                tmp_path / "tcluster" / name
            ).read_bytes()
        a = (tmp_path / "pool" / "episodes.csv").read_bytes()
        b = (tmp_path / "cluster" / "episodes.csv").read_bytes()
        assert a == b
    finally:
        subprocess.run([ray, "stop", "--force"], capture_output=True, timeout=120, env=env)
