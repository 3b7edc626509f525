"""Several seeds of one method at once (``auvctl train METHOD --seeds 0-4``).

Each seed is an ordinary, resumable ``auvctl train METHOD --seed S --out DIR/METHOD-seedS``
run: on the local machine as child processes (at most ``workers`` at a time, one torch
thread each), or as Ray tasks (``--executor ray``; ``RAY_ADDRESS`` points at a cluster,
whose nodes must all see the run folder, e.g. a shared file system).  Interrupting stops
every seed at its last checkpoint; the same command resumes them all.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from auvctl.errors import UserError

#: most seeds one command starts
MAX_SEEDS = 100


def parse_seeds(text: str) -> list[int]:
    """``"0-4"``, ``"0,2,5"`` or a mix (``"0-2,7"``) -> sorted distinct seeds."""
    seeds: set[int] = set()
    for part in (p.strip() for p in text.split(",")):
        lo, sep, hi = part.partition("-")
        try:
            a = int(lo)
            b = int(hi) if sep else a
        except ValueError:
            raise UserError(f"--seeds {text!r}: expected e.g. 0-4 or 0,2,5") from None
        if a < 0 or b < a:
            raise UserError(f"--seeds {text!r}: ranges go up from 0 (e.g. 0-4)")
        if b - a + 1 > MAX_SEEDS or len(seeds) + b - a + 1 > 2 * MAX_SEEDS:
            raise UserError(f"--seeds {text!r}: at most {MAX_SEEDS} seeds per command")
        seeds.update(range(a, b + 1))
        if len(seeds) > MAX_SEEDS:
            raise UserError(f"--seeds {text!r}: at most {MAX_SEEDS} seeds per command")
    return sorted(seeds)


def seed_command(method: str, seed: int, out: Path, extra: list[str]) -> list[str]:
    """The single-seed command line of one seed (always resuming)."""
    return [sys.executable, "-m", "auvctl", "train", method, "--seed", str(seed), "--out",
            str(out), "--resume", *extra]  # fmt: skip


def _death_signal() -> Callable[[], None] | None:
    """A ``preexec_fn`` that makes Linux send the child SIGTERM when the parent dies
    (looked up here, in the parent: the child only calls it)."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        import ctypes
        import signal

        prctl = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover
        return None
    sig = int(signal.SIGTERM)
    return lambda: prctl(1, sig)  # PR_SET_PDEATHSIG


def _pump(proc: subprocess.Popen[str], prefix: str, log: Callable[[str], None]) -> None:
    assert proc.stderr is not None
    for line in proc.stderr:
        log(f"{prefix} {line.rstrip()}")


def run_local(
    jobs: list[tuple[int, list[str]]], workers: int, log: Callable[[str], None]
) -> dict[int, int]:
    """Run ``(seed, command)`` jobs, at most ``workers`` at once; their stderr lines go to
    ``log`` prefixed ``[seed S]``.  Returns each seed's exit code."""
    codes: dict[int, int] = {}
    pending = list(jobs)
    preexec = _death_signal()
    running: list[tuple[int, subprocess.Popen[str], threading.Thread]] = []
    try:
        while pending or running:
            while pending and len(running) < workers:
                seed, cmd = pending.pop(0)
                proc = subprocess.Popen(
                    cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                    preexec_fn=preexec,
                )  # fmt: skip
                th = threading.Thread(target=_pump, args=(proc, f"[seed {seed}]", log))
                th.start()
                running.append((seed, proc, th))
            ended = [item for item in running if item[1].poll() is not None]
            if not ended:
                time.sleep(0.5)
                continue
            for item in ended:
                seed, proc, th = item
                th.join()
                codes[seed] = proc.returncode
                running.remove(item)
                log(f"[seed {seed}] finished (exit code {proc.returncode})")
    finally:
        for _, proc, _ in running:  # interrupted: the children stop at their checkpoints
            proc.terminate()
    return codes


def _ray_job(cmd: list[str]) -> tuple[int, str]:
    res = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    return res.returncode, res.stderr[-4000:]


def run_ray(jobs: list[tuple[int, list[str]]], log: Callable[[str], None]) -> dict[int, int]:
    """The same jobs as Ray tasks (one CPU each); ``RAY_ADDRESS`` selects a cluster."""
    try:
        import ray
    except ImportError:
        raise UserError("--executor ray needs Ray: pip install 'auvctl[ray]'") from None
    started = not ray.is_initialized()
    if started:
        address = os.environ.get("RAY_ADDRESS")
        try:
            if address:  # a cluster: connect, with its resources and settings
                ray.init(address=address, log_to_driver=False)
            else:
                ray.init(include_dashboard=False, log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise UserError(f"--executor ray: cannot start or reach Ray ({exc})") from None
    try:
        remote = ray.remote(num_cpus=1)(_ray_job)
        refs = {remote.remote(cmd): seed for seed, cmd in jobs}
        codes: dict[int, int] = {}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            code, tail = ray.get(done[0])
            seed = refs[done[0]]
            codes[seed] = code
            last = tail.strip().splitlines()[-1] if tail.strip() else ""
            log(f"[seed {seed}] finished (exit code {code}) {last}")
        return codes
    finally:
        if started:
            ray.shutdown()
