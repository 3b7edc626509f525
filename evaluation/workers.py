"""Episodes in worker processes with a wall-clock deadline each, ended promptly.

At most one episode per worker is in flight, so each starts when it is handed over.  An
episode still running :data:`DEADLINE_FACTOR` times its scenario's time limit (wall-clock
seconds against simulated seconds; at least :data:`DEADLINE_MIN_S`) after it was handed
over is taken as hung (a stopped process, a solver that never returns): every worker is
killed, the other episodes in flight are handed to fresh workers, and the late one runs
once more; late again, it is recorded as ``controller_error``.  A worker that dies
(``kill -9``, out of memory) ends the run with one line; what finished is saved, and
running the command again resumes.  Leaving (Ctrl-C included) kills the workers, so it
takes seconds whatever they do.
"""

from __future__ import annotations

import math
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from auvctl.errors import UserError
from auvctl.evaluation.metrics import METRIC_COLUMNS
from auvctl.evaluation.runner import EpisodeResult, EpisodeTask, run_episode

DEADLINE_FACTOR = 2.0  # wall-clock s per simulated s of the time limit (episodes run faster)
DEADLINE_MIN_S = 120.0  # s: a worker's first episode also imports and compiles
POLL_S = 0.5  # s between deadline checks


class WorkerDied(UserError):
    """A worker process ended without a result (killed, out of memory)."""


def deadline_s(task: EpisodeTask) -> float:
    """The wall-clock seconds episode ``task`` may take (``$AUVCTL_EPISODE_DEADLINE_S``
    overrides)."""
    env = os.environ.get("AUVCTL_EPISODE_DEADLINE_S")
    if env:
        try:
            v = float(env)
        except ValueError:
            v = math.nan
        if not (math.isfinite(v) and v > 0):
            raise UserError(f"AUVCTL_EPISODE_DEADLINE_S={env!r} is not a positive number (s)")
        return v
    return max(DEADLINE_MIN_S, DEADLINE_FACTOR * task.scenario.time_limit)


def late_result(task: EpisodeTask, limit: float) -> EpisodeResult:
    """The row of an episode that twice ran past its deadline: ``controller_error``."""
    row = {
        "method": task.method.name, "scenario": task.scenario.name, "run": task.run,
        "seed": task.seed, "outcome": "controller_error",
        "reason": f"no result within the {limit:.0f} s deadline, twice (stopped or hung)",
        "success": 0, **dict.fromkeys(METRIC_COLUMNS, math.nan), "controller_stats": "",
        "config_hash": task.config_hash,
    }  # fmt: skip
    timing = {"method": task.method.name, "scenario": task.scenario.name, "run": task.run,
              "steps": 0, "act_median_us": math.nan, "act_p99_us": math.nan,
              "env_step_mean_us": math.nan, "episode_wall_s": limit,
              "harness_overhead": math.nan}  # fmt: skip
    return EpisodeResult(row=row, timing=timing, build="")


def _kill(pool: ProcessPoolExecutor) -> None:
    """Kill every worker of ``pool`` (a stopped one too) and let the pool go."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        try:
            os.kill(p.pid, signal.SIGKILL)
        except (ProcessLookupError, OSError, TypeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        p.join(timeout=5.0)


def _dead_worker(pool: ProcessPoolExecutor) -> str:
    """'PID (signal N)' of a worker that has ended, or 'a worker' where none is known."""
    for pid, p in (getattr(pool, "_processes", None) or {}).items():
        if p.exitcode is not None:
            code = p.exitcode
            return f"{pid} ({'signal ' + str(-code) if code < 0 else 'exit ' + str(code)})"
    return "?"


def run_pool(
    tasks: list[EpisodeTask], make_pool: Callable[[], ProcessPoolExecutor], workers: int
) -> Iterator[EpisodeResult]:
    """Results of ``tasks`` in completion order (see the module docstring)."""
    pending: deque[EpisodeTask] = deque(tasks)
    inflight: dict[Future[Any], tuple[EpisodeTask, float]] = {}
    late: set[tuple[str, str, int]] = set()
    pool = make_pool()
    try:
        while pending or inflight:
            while pending and len(inflight) < workers:
                t = pending.popleft()
                inflight[pool.submit(run_episode, t)] = (t, time.monotonic())
            done, _ = wait(list(inflight), timeout=POLL_S, return_when=FIRST_COMPLETED)
            for f in done:
                inflight.pop(f)
                try:
                    yield f.result()
                except BrokenProcessPool:
                    raise WorkerDied(
                        f"worker {_dead_worker(pool)} died (killed, or out of memory); "
                        "what finished is saved: rerun the same command to resume"
                    ) from None
            now = time.monotonic()
            overdue = [t for t, t0 in inflight.values() if now - t0 > deadline_s(t)]
            if not overdue:
                continue
            _kill(pool)
            again = [t for t, _ in inflight.values()]
            inflight.clear()
            pool = make_pool()
            for t in reversed(again):
                key = (t.method.name, t.scenario.name, t.run)
                if t in overdue and key in late:
                    yield late_result(t, deadline_s(t))
                    continue
                if t in overdue:
                    late.add(key)
                    print(f"compare: {key[0]} {key[1]} run {key[2]} passed its "
                          f"{deadline_s(t):.0f} s deadline; its worker was killed, running "
                          "it once more", file=sys.stderr)  # fmt: skip
                pending.appendleft(t)
    finally:
        _kill(pool)


class _Late(BaseException):
    """Raised by the alarm in a serial run (a BaseException: no controller catches it)."""


def _alarm(seconds: float) -> Any:
    """A context that raises :class:`_Late` after ``seconds``, and again each second
    while it lasts (code that swallows one, a library's ``except BaseException``, does
    not end the deadline); main thread only."""
    import contextlib
    import threading

    @contextlib.contextmanager
    def ctx() -> Iterator[None]:
        if threading.current_thread() is not threading.main_thread():
            yield
            return
        armed = [True]

        def ring(signum: int, frame: Any) -> None:
            if armed[0]:
                raise _Late

        old = signal.signal(signal.SIGALRM, ring)
        signal.setitimer(signal.ITIMER_REAL, seconds, 1.0)
        try:
            yield
        finally:
            armed[0] = False
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.signal(signal.SIGALRM, old)

    return ctx()


def run_serial(tasks: list[EpisodeTask]) -> Iterator[EpisodeResult]:
    """Results of ``tasks`` in this process, each under its deadline (a hang inside
    compiled code that never returns to Python is not interrupted: use workers)."""
    from auvctl.evaluation import runner

    for t in tasks:
        limit = deadline_s(t)
        for attempt in (0, 1):
            runner._setup(t)  # building the controller and environment is not the episode
            try:
                with _alarm(limit):
                    res = run_episode(t)
                break
            except _Late:
                runner._CACHE.clear()  # its environment and controller stopped mid-step
                res = late_result(t, limit)
                if not attempt:
                    where = f"{t.method.name} {t.scenario.name} run {t.run}"
                    print(f"compare: {where} passed its {limit:.0f} s deadline; running it "
                          "once more", file=sys.stderr)  # fmt: skip
        yield res
