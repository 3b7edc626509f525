"""``auvctl compare``: every method through the same episodes, written durably, resumable.

Episode i of scenario S gets the seed ``episode_seed("compare", base_seed, S, i)``
(:mod:`auvctl.seeds`) for every method: common random numbers, so the methods are
compared on identical worlds and paired tests apply.  Each finished episode is appended
to ``episodes.csv`` and fsynced; rerunning the same command in the same folder skips what
is there.  At the end the files are rewritten in a fixed order, so the same command gives
byte-identical ``episodes.csv`` and ``summary.csv`` whatever the number of workers.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from auvctl import __version__
from auvctl.errors import UserError
from auvctl.evaluation.episodes import (
    EPISODE_COLUMNS,
    TIMING_COLUMNS,
    Appender,
    check_against_run,
    read_rows,
    read_run_json,
    write_rows,
    write_text_atomic,
)
from auvctl.evaluation.fingerprint import code_fingerprint
from auvctl.evaluation.registry import MethodSpec, MethodUnavailable, available_methods, resolve
from auvctl.evaluation.runner import EpisodeResult, EpisodeTask, run_episode
from auvctl.evaluation.workers import run_pool, run_serial
from auvctl.provenance import git_commit
from auvctl.safeio import open_nofollow, refuse_links
from auvctl.seeds import episode_seed
from auvctl.world.scenarios import SCENARIOS, Scenario, get_scenario

MAX_RUNS = 10_000  # episodes per scenario and method (the paper's tables use 100)
MAX_WORKERS = 512  # worker processes (each holds its own environments and controllers)
EXECUTORS = ("process", "ray")


@dataclass
class CompareSettings:
    """What ``auvctl compare`` was asked to do."""

    scenarios: list[str]
    methods: list[str]
    runs: int = 100
    seed: int = 2026
    out: Path = Path("runs/latest")
    workers: int = 0  # 0: one per core
    executor: str = "process"
    ray_address: str | None = None  # an existing Ray cluster (else $RAY_ADDRESS, else local)
    resume: bool = False
    trajectory_runs: int = 3  # runs per (method, scenario) whose trajectories are saved
    progress: bool = True
    method_options: dict[str, dict[str, Any]] | None = None
    scenario_overrides: dict[str, Any] | None = None  # e.g. held-out conditions
    condition: str = "nominal"  # the name of those overrides (run.json, report)


def parse_list(text: str, known: Iterable[str], what: str) -> list[str]:
    """Comma-separated names or ``all`` -> list, checked against ``known``."""
    known = list(known)
    if text.strip() == "all":
        return known
    items = [t.strip() for t in text.split(",") if t.strip()]
    if not items:
        raise UserError(f"--{what} is empty; give names separated by commas, or all")
    for it in items:
        if it not in known:
            raise UserError(f"unknown {what[:-1]} {it!r}; choose from {', '.join(known)} or all")
    return list(dict.fromkeys(items))


def _hash(obj: Any) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()[:16]


def episode_config(
    spec: MethodSpec, sc: Scenario, base_seed: int, weights: str | None = None
) -> dict[str, Any]:
    """Everything that determines an episode's row (its hash is stored per row): the
    method, its options, the scenario, the base seed and the episode code's fingerprint
    (not the version label: a release changes no episode); ``weights``: the SHA-256 of a
    learned method's weights."""
    d = {
        "method": spec.name,
        "target": spec.target,
        "options": spec.options,
        "scenario": sc.as_dict(),
        "base_seed": base_seed,
        "code": code_fingerprint(),
    }
    if weights is not None:
        d["weights"] = weights
    return d


class _Progress:
    """A rich progress bar on a terminal, plain lines otherwise."""

    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.done = total, 0
        self.enabled = enabled and total > 0
        self.t0 = time.time()
        self.last = 0.0
        self.bar = None
        if self.enabled and sys.stderr.isatty():
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("compare"),
                BarColumn(),
                MofNCompleteColumn(),
                TimeRemainingColumn(),
                transient=False,
            )
            self.task = self.bar.add_task("episodes", total=total)
            self.bar.start()

    def advance(self) -> None:
        self.done += 1
        if not self.enabled:
            return
        if self.bar is not None:
            self.bar.update(self.task, advance=1)
            return
        now = time.time()
        if now - self.last >= 5.0 or self.done == self.total:
            self.last = now
            el = now - self.t0
            eta = el / self.done * (self.total - self.done)
            sys.stderr.write(
                f"compare: {self.done}/{self.total} episodes "
                f"({100 * self.done / self.total:.0f} %), elapsed {el:.0f} s, "
                f"ETA {eta:.0f} s\n"
            )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()


def _executor(
    kind: str, workers: int, ray_address: str | None = None
) -> tuple[Callable[[list[EpisodeTask]], Iterable[EpisodeResult]], Callable[[], None]]:
    """(map-as-completed function, shutdown) for the chosen executor."""
    if workers == 1 and kind == "process":
        return run_serial, (lambda: None)
    if kind == "process":
        import multiprocessing as mp

        ctx = mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")

        def make_pool() -> ProcessPoolExecutor:
            return ProcessPoolExecutor(
                max_workers=workers, mp_context=ctx, initializer=_worker_init,
                initargs=(os.getpid(),),
            )  # fmt: skip

        return (lambda tasks: run_pool(tasks, make_pool, workers)), (lambda: None)
    if kind == "ray":
        try:
            import ray
        except ImportError:
            raise UserError("--executor ray needs Ray: pip install 'auvctl[ray]'") from None
        started = False
        address = ray_address or os.environ.get("RAY_ADDRESS")
        if not ray.is_initialized():
            try:
                if address:  # a cluster: its resources, not --workers
                    ray.init(address=address, log_to_driver=False)
                else:  # a private local instance
                    ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                raise UserError(f"--executor ray: cannot start or reach Ray ({exc})") from None
            started = True
        remote = ray.remote(run_episode)

        def run_ray(tasks: list[EpisodeTask]) -> Iterable[EpisodeResult]:
            pending = [remote.remote(t) for t in tasks]
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                yield ray.get(done[0])

        return run_ray, (lambda: ray.shutdown() if started else None)
    raise UserError(f"unknown --executor {kind!r}; choose {' or '.join(EXECUTORS)}")


def _worker_init(parent: int) -> None:
    """Workers leave Ctrl-C to the parent (which saves what finished and stops them), and
    die with it: a killed compare leaves no worker behind."""
    import signal
    import threading

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with, args=(parent,), daemon=True).start()


def _exit_with(parent: int) -> None:
    """Wait (in a thread) for process ``parent`` to end, then end this process."""
    import select

    try:
        fd = os.pidfd_open(parent)  # Linux >= 5.3: readable once the process has exited
    except (AttributeError, OSError):
        fd = None
    if fd is not None:
        select.select([fd], [], [])
    else:  # pragma: no cover - other systems: poll
        while True:
            try:
                os.kill(parent, 0)
            except ProcessLookupError:
                break
            time.sleep(1.0)
    os._exit(1)


def _check_out(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise UserError(f"cannot write to --out {out}: {exc.strerror or exc}") from None


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold ``out`` for this process alone: a second compare into the same folder is
    refused (one line naming the holder's PID) instead of interleaving its rows."""
    fd = open_nofollow(out / ".compare.lock", os.O_RDWR | os.O_CREAT)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            raise UserError(
                f"{out} is in use by another auvctl compare (PID {holder}); wait for it to "
                "finish, or use another --out"
            ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def run_compare(s: CompareSettings, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or resume) a comparison into ``s.out``; returns a summary dict.  Refused
    before anything is run, it leaves nothing behind (no folder, no lock)."""
    _check_settings(s)
    out = Path(s.out)
    if s.resume and not (out / "run.json").exists():
        raise UserError(f"--resume: {out} holds no comparison to resume")
    new_folder, lock = not out.exists(), out / ".compare.lock"
    new_lock = not os.path.lexists(lock)
    _check_out(out)
    try:
        with folder_lock(out):
            return _run_compare(s, log)
    except UserError:
        if new_lock and not (out / "run.json").exists():
            with contextlib.suppress(OSError):
                lock.unlink()
                if new_folder:
                    out.rmdir()
        raise


def _check_settings(s: CompareSettings) -> None:
    if s.runs < 1:
        raise UserError("--runs must be at least 1")
    if s.runs > MAX_RUNS:
        raise UserError(f"--runs {s.runs} is more than {MAX_RUNS} episodes per scenario")
    if s.workers < 0:
        raise UserError("--workers must be 0 (one per core) or more")
    if s.workers > MAX_WORKERS:
        raise UserError(f"--workers {s.workers} is more than {MAX_WORKERS}; use 0 (one per core)")
    if s.trajectory_runs < 0:
        raise UserError("--trajectories must be 0 or more")
    if s.executor not in EXECUTORS:
        raise UserError(f"unknown --executor {s.executor!r}; choose {' or '.join(EXECUTORS)}")
    if str(s.out).strip() in ("", "."):
        raise UserError("--out must name a folder for the results (not the current folder)")


def _int(v: Any, where: Path) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < 0:
        raise UserError(f"{where}: runs is {v!r}, not a count; it was not written by compare")
    return v


def _check_hashes(rows: list[dict[str, Any]], hashes: dict[str, dict[str, str]], out: Path) -> None:
    """Rows of a method now run must carry this run's config_hash."""
    for r in rows:
        h = hashes.get(r["method"], {}).get(r["scenario"])
        if h is not None and r["config_hash"] != h:
            raise UserError(
                f"{out} holds {r['method']} results made with other weights or options; "
                "use another --out or delete it"
            )


def check_metric_definitions(name: str, scenarios: list[Scenario], overrides: dict) -> None:
    """UserError where a method's environment settings would change how a metric of
    episodes.csv is computed: peak_cti is the continuous CTI with the harness's CTI
    parameters, so a policy may not set others (its observation would use them too)."""
    if not overrides:
        return
    from auvctl.env.config import make_config

    for sc in scenarios[:1]:
        try:
            mine, harness = make_config(sc, **overrides), make_config(sc)
        except (TypeError, ValueError) as exc:
            raise UserError(f"{name}: its environment settings are not usable ({exc})") from None
        if mine.risk_config.cti != harness.risk_config.cti:
            raise UserError(
                f"{name}: its policy sets env.risk_config.cti ({mine.risk_config.cti}), which "
                "would change how peak_cti is scored; a policy may not change a metric's "
                "definition (remove that key from its sidecar)"
            )


def _check_build(res: EpisodeResult, meta: dict[str, Any], meta_path: Path) -> None:
    """Record the simulator build of the folder's first episode in run.json; refuse an
    episode of another build (their rows differ in the last digits)."""
    if not res.build:
        return
    have = meta.get("sim_build")
    if have is None:
        meta["sim_build"] = res.build
        write_text_atomic(meta_path, json.dumps(meta, indent=1, sort_keys=True, default=str) + "\n")
    elif have != res.build:
        raise UserError(
            f"{res.row['method']} {res.row['scenario']} run {res.row['run']} ran on the "
            f"{res.build} simulator build, but {meta_path.parent}'s rows on the {have} build "
            "(results of two builds never mix); use another --out, or set AUVCTL_CODEGEN"
        )


def _close(results: Iterable[EpisodeResult]) -> None:
    close = getattr(results, "close", None)
    if close is not None:
        close()


def _run_compare(s: CompareSettings, log: Callable[[str], None]) -> dict[str, Any]:
    workers = s.workers or (os.cpu_count() or 1)
    out = Path(s.out)
    refuse_links(out)
    scen_objs = []
    for name in s.scenarios:
        sc = get_scenario(name)
        if s.scenario_overrides:
            sc = sc.with_overrides(**s.scenario_overrides)
        scen_objs.append(sc)

    specs: list[MethodSpec] = []
    unavailable: dict[str, str] = {}
    weights: dict[str, str | None] = {}
    for name in s.methods:
        given = (s.method_options or {}).get(name)
        try:
            spec = resolve(name, given)
        except ValueError as exc:  # an unknown name, or an option the name already sets
            raise UserError(str(exc)) from None
        try:
            ctrl = spec.make()
            weights[name] = getattr(ctrl, "weights_sha256", None)
            overrides = dict(getattr(ctrl, "env_overrides", {}) or {})
            ctrl.close()
            check_metric_definitions(name, scen_objs, overrides)
            specs.append(spec)
        except MethodUnavailable as exc:
            unavailable[name] = str(exc)
            log(str(exc))
        except (TypeError, ValueError) as exc:  # an option the method does not take
            if not given:
                raise
            raise UserError(f"--method-option for {name}: {exc}") from None

    code = code_fingerprint()
    run_meta = {
        "experiment_hash": _hash(
            {
                "scenarios": {sc.name: sc.as_dict() for sc in scen_objs},
                "seed": s.seed,
                "code": code,
                "method_options": s.method_options or {},
            }
        ),
        "auvctl_version": __version__,
        "code_fingerprint": code,
        "base_seed": s.seed,
        "condition": s.condition,
        "method_options": s.method_options or {},
        "scenarios": {sc.name: sc.as_dict() for sc in scen_objs},
    }
    meta_path = out / "run.json"
    ep_path, tm_path = out / "episodes.csv", out / "timing.csv"
    old = read_run_json(meta_path) if meta_path.exists() else None
    if old is not None:
        if old.get("experiment_hash") != run_meta["experiment_hash"]:
            raise UserError(
                f"{out} holds a comparison made with another configuration or code (seed, "
                "scenario parameters or auvctl's sources differ); use another --out or delete it"
            )
    runs_before = _int(old.get("runs", 0), meta_path) if old is not None else 0
    existing = read_rows(ep_path, EPISODE_COLUMNS, max(runs_before, s.runs), warn=log)
    if old is not None:
        check_against_run(existing, old, str(ep_path))
    hashes = {
        spec.name: {
            sc.name: _hash(episode_config(spec, sc, s.seed, weights.get(spec.name)))
            for sc in scen_objs
        }
        for spec in specs
    }
    _check_hashes(existing, hashes, out)
    existing_t = read_rows(tm_path, TIMING_COLUMNS)
    done_keys = {(r["method"], r["scenario"], int(r["run"])) for r in existing}
    write_rows(ep_path, EPISODE_COLUMNS, existing)  # drop a torn last line, if any
    write_rows(
        tm_path,
        TIMING_COLUMNS,
        [r for r in existing_t if (r["method"], r["scenario"], int(r["run"])) in done_keys],
    )
    meta = dict(run_meta)
    meta.update(
        {
            "command": " ".join(sys.argv),
            "git_commit": git_commit(),
            "methods": [sp.name for sp in specs],
            "unavailable": unavailable,
            "runs": s.runs,
        }
    )
    meta["config_hashes"] = hashes
    if old is not None:
        meta["methods"] = list(dict.fromkeys([*old.get("methods", []), *meta["methods"]]))
        meta["runs"] = max(runs_before, s.runs)
        for m, by_sc in (old.get("config_hashes") or {}).items():
            if isinstance(by_sc, dict):
                meta["config_hashes"][m] = {**by_sc, **hashes.get(m, {})}
        if old.get("sim_build"):
            meta["sim_build"] = old["sim_build"]
    write_text_atomic(meta_path, json.dumps(meta, indent=1, sort_keys=True, default=str) + "\n")

    tasks = []
    for sc in scen_objs:
        for spec in specs:
            h = hashes[spec.name][sc.name]
            for i in range(s.runs):
                if (spec.name, sc.name, i) in done_keys:
                    continue
                tasks.append(
                    EpisodeTask(
                        spec,
                        sc,
                        i,
                        episode_seed("compare", s.seed, sc.name, i),
                        record_trajectory=i < s.trajectory_runs,
                        config_hash=h,
                    )
                )
    if done_keys:
        log(f"resuming: {len(done_keys)} episodes already in {ep_path}, {len(tasks)} to run")
    ep_app, tm_app = Appender(ep_path, EPISODE_COLUMNS), Appender(tm_path, TIMING_COLUMNS)
    prog = _Progress(len(tasks), s.progress)
    run, shutdown = _executor(s.executor, workers, s.ray_address)
    t0 = time.time()
    n_done = 0
    results = run(tasks)
    try:
        for res in results:
            _check_build(res, meta, meta_path)
            if res.trajectory is not None:
                d = out / "trajectories" / res.row["method"] / res.row["scenario"]
                d.mkdir(parents=True, exist_ok=True)
                tmp = d / f"run{res.row['run']:04d}.tmp.npz"
                np.savez_compressed(tmp, **res.trajectory)
                os.replace(tmp, d / f"run{res.row['run']:04d}.npz")
            ep_app.add(res.row)
            tm_app.add(res.timing)
            n_done += 1
            prog.advance()
    except KeyboardInterrupt:
        prog.close()
        _close(results)
        shutdown()
        ep_app.close()
        tm_app.close()
        log(
            f"interrupted: {len(done_keys) + n_done} episodes are saved in {out}; "
            "run the same command again to resume"
        )
        raise
    finally:
        prog.close()
        _close(results)
        ep_app.close()
        tm_app.close()
    shutdown()
    wall = time.time() - t0
    # fixed order: scenario order, method order, run
    order_s = {n: i for i, n in enumerate(SCENARIOS)}
    order_m = {n: i for i, n in enumerate(available_methods())}

    def key(r: dict[str, Any]) -> tuple[int, int, str, int]:
        return (
            order_s.get(r["scenario"], 99),
            order_m.get(r["method"], 99),
            r["method"],
            int(r["run"]),
        )

    rows = sorted(read_rows(ep_path, EPISODE_COLUMNS), key=key)
    write_rows(ep_path, EPISODE_COLUMNS, rows)
    write_rows(tm_path, TIMING_COLUMNS, sorted(read_rows(tm_path, TIMING_COLUMNS), key=key))
    from auvctl.evaluation.report import write_report

    write_report(out)
    return {
        "episodes_run": n_done,
        "episodes_total": len(rows),
        "wall_s": wall,
        "workers": workers,
        "unavailable": unavailable,
    }
