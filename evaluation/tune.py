"""``auvctl tune METHOD[,METHOD...]``: equal-budget hyperparameter search on Optuna.

One study per method in one SQLite file (``--storage``), so a study resumes after a kill
or the end of a session: a trial that was running is marked failed by Optuna's heartbeat
and retried once with the same parameters.  A trial, top to bottom:

1. sample the family's space (:mod:`auvctl.evaluation.search_space`) with a seeded TPE
   sampler (the first trial of every study is the method's current defaults);
2. train with those settings on training seed ``TRIAL_SEED0 + trial number`` (never a
   shipped seed) for ``--steps`` environment steps, or ``--fraction`` of the method's own
   training budget (one share for all, or one per method, ``ppo=0.6,capf-td3=0.2``, sized
   so that every method's trials cost about the same CPU time), optionally cut at
   ``--cpu-budget`` CPU seconds (which grow with the machine's load: such trials do not
   repeat); every periodic evaluation (train-eval seeds) is reported to a median pruner;
3. score the final policy on ``--episodes`` **tune-eval** episodes per scenario (their own
   seed range, :mod:`auvctl.evaluation.seed_ranges`): objective = success % - 0.001 x mean
   total rudder variation (deg) - 0.0001 x mean mission time (s) over successful episodes,
   i.e. success first, rudder and then time only as tie-breaks (one episode of 300 is
   0.33 points; the rudder term stays below that up to 330 deg).

A study records its trial budget (steps, CPU cut, episodes) when it is created and refuses
to resume under another, so one study's trials are always comparable.  Several methods
tune round-robin (the one with the fewest counted trials goes next), so an
interrupted run leaves the budgets even.  ``--workers N`` runs N such loops at once on the
same storage; ``--executor ray`` runs them as Ray tasks (``--ray-address`` or
``$RAY_ADDRESS``), which must reach the same storage (a shared file or a database URL).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
import zlib
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from auvctl.errors import UserError

#: tuning trains on training seeds TRIAL_SEED0 + trial number (shipped seeds are 0-4)
TRIAL_SEED0 = 10
#: objective weights of the tie-breaks (per deg of rudder, per s of mission time)
W_RUDDER, W_TIME = 1e-3, 1e-4
#: tunable methods (their own study each)
TUNABLE = ("ppo", "hdao", "capf-td3")
DEFAULT_STORAGE = "runs/tune/study.db"
#: the median pruner's warm-up: a trial is pruned at its PRUNE_FROM-th periodic evaluation
#: at the earliest, so a method whose trials report fewer (C-APF-TD3's) is never pruned
PRUNE_FROM = 3


@dataclass(frozen=True)
class TuneSettings:
    """What ``auvctl tune`` was asked to do."""

    methods: tuple[str, ...]
    trials: int = 24  # per method, hand-tuned history included
    steps: int | None = None  # per trial; None: fraction x the method's training budget
    #: share of each method's training budget a trial trains, when steps is None ("*": all)
    fraction: dict[str, float] = field(default_factory=lambda: {"*": 1.0})
    cpu_budget: float | None = None  # CPU seconds of training per trial
    episodes: int = 100  # tune-eval episodes per scenario
    seed: int = 0  # the samplers' seed
    storage: str = DEFAULT_STORAGE
    work: str = "runs/tune"  # trial training folders
    history: bool = True  # count (and enqueue) the hand-tuned settings of the past


def objective_value(success: float, rud_deg: float, time_s: float) -> float:
    """Success % first; rudder (deg) and mission time (s) only break near-ties."""
    rud = 0.0 if rud_deg != rud_deg else rud_deg  # NaN (no success): no tie-break
    tim = 0.0 if time_s != time_s else time_s
    return 100.0 * success - W_RUDDER * rud - W_TIME * tim


def storage_url(text: str) -> str:
    """A path -> ``sqlite:///`` URL (its folder created); a URL is passed through."""
    if "://" in text:
        return text
    path = Path(text)
    if path.exists() and not path.is_file():
        raise UserError(f"--storage {text}: not a file; give a SQLite file or a database URL")
    path.parent.mkdir(parents=True, exist_ok=True)
    return f"sqlite:///{path.resolve()}"


def parse_fraction(text: str) -> dict[str, float]:
    """``--fraction``: one share for every method (``0.5``) or shares per method
    (``ppo=0.6,hdao=0.5,capf-td3=0.2``; a bare number among them sets the rest)."""
    out: dict[str, float] = {}
    for part in (p.strip() for p in text.split(",") if p.strip()):
        name, eq, value = part.rpartition("=")
        name = name.strip() if eq else "*"
        if not name:
            raise UserError(f"--fraction {part}: name the method before '=' (ppo=0.5)")
        if name in out:
            what = "the share of every method" if name == "*" else name
            raise UserError(f"--fraction {text}: {what} given twice")
        if name != "*" and name not in TUNABLE:
            raise UserError(f"--fraction {part}: {name} is not tunable ({', '.join(TUNABLE)})")
        try:
            f = float(value)
        except ValueError:
            raise UserError(f"--fraction {part}: {value!r} is not a number") from None
        if not 0 < f <= 10:
            raise UserError(f"--fraction {part}: a share must be in (0, 10]")
        out[name] = f
    if not out:
        raise UserError("--fraction: give a share (0.5) or shares per method (ppo=0.5,...)")
    return out


def trial_budget(s: TuneSettings, method: str) -> dict[str, Any]:
    """What one trial of ``method`` gets: environment steps, the CPU cut (s) and the
    tune-eval episodes per scenario."""
    from auvctl.commands.train import trainer_module

    total = trainer_module(method).default_config(method).total_steps
    share = s.fraction.get(method, s.fraction.get("*", 1.0))
    steps = s.steps or max(1, round(share * total))
    return {"steps": steps, "cpu_budget": s.cpu_budget, "episodes": s.episodes}


def _recorded_budget(study: Any, method: str) -> dict[str, Any] | None:
    """The budget a study was created with (older studies: from their stored settings)."""
    if "budget" in study.user_attrs:
        return dict(study.user_attrs["budget"])
    old = study.user_attrs.get("settings")
    if not old:
        return None
    frac = old.get("fraction", 1.0)
    frac = frac if isinstance(frac, dict) else {"*": float(frac)}
    keep = {k: old[k] for k in ("steps", "cpu_budget", "episodes") if k in old}
    return trial_budget(TuneSettings(methods=(method,), fraction=frac, **keep), method)


def _sampler_seed(seed: int, method: str, loop: int = 0, start: int = 0) -> int:
    """The sampler's seed of trial loop ``loop`` opening a study that holds ``start`` trials:
    the same history and loop give the same proposals, while parallel loops and resumed
    ones draw their own (one seed for all would propose the same settings twice)."""
    return zlib.crc32(f"{seed}:{method}:{loop}:{start}".encode()) % 2**31


def _sampler(seed: int) -> Any:
    import optuna

    return optuna.samplers.TPESampler(seed=seed, n_startup_trials=8, multivariate=True)


def open_study(settings: TuneSettings, method: str, loop: int = 0) -> Any:
    """The study of ``method`` in the storage (created, with its first trials enqueued), its
    sampler seeded for trial loop ``loop`` (:func:`_sampler_seed`)."""
    import warnings

    import optuna
    from optuna.storages import RDBStorage, RetryHeartbeatStaleTrialCallback

    from auvctl.evaluation.search_space import FAMILY

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    storage = RDBStorage(
        storage_url(settings.storage),
        heartbeat_interval=60,
        grace_period=180,
        heartbeat_stale_trial_callback=RetryHeartbeatStaleTrialCallback(max_retry=1),
    )
    names = {s.study_name for s in optuna.get_all_study_summaries(storage)}
    study = optuna.create_study(
        storage=storage,
        study_name=method,
        direction="maximize",
        load_if_exists=True,
        sampler=_sampler(_sampler_seed(settings.seed, method, loop)),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=PRUNE_FROM),
    )
    start = len(study.get_trials(deepcopy=False))
    study.sampler = _sampler(_sampler_seed(settings.seed, method, loop, start))
    budget = trial_budget(settings, method)
    if method not in names:
        study.set_user_attr("budget", budget)
        _seed_study(study, settings, FAMILY[method] or method)
        return study
    before = _recorded_budget(study, method)
    if before is not None and before != budget:
        raise UserError(
            f"the {method} study in {settings.storage} trains {_said(before)}, this run asks "
            f"{_said(budget)}: rerun with its --steps/--fraction/--cpu-budget/--episodes, or "
            "give another --storage"
        )
    if "budget" not in study.user_attrs:  # an older study: its budget written down now
        study.set_user_attr("budget", before or budget)
    return study


def _said(b: dict[str, Any]) -> str:
    cut = "no CPU cut" if b["cpu_budget"] is None else f"cut at {b['cpu_budget']} CPU s"
    return f"{b['steps']} steps a trial ({cut}, {b['episodes']} tune-eval episodes)"


def _seed_study(study: Any, settings: TuneSettings, family: str) -> None:
    """A new study's first trials: the defaults, then the history's in-space settings."""
    from auvctl.evaluation.search_space import default_params
    from auvctl.evaluation.tuning_history import in_space_history

    study.set_user_attr("family", family)
    study.set_user_attr("settings", asdict(settings))
    study.enqueue_trial(default_params(family), user_attrs={"source": "default"})
    if settings.history:
        for entry in in_space_history(study.study_name):
            study.enqueue_trial(entry["params"], user_attrs={"source": f"history: {entry['name']}"})


def setting_key(params: dict[str, Any]) -> str:
    """A trial's setting as one string: two trials with the same key tried one setting."""
    return json.dumps(params, sort_keys=True)


def counted(study: Any, settings: TuneSettings) -> int:
    """Trials that count against the budget: the distinct settings that finished or were
    pruned (a setting tried again counts once), plus the out-of-space hand-tuned history."""
    from optuna.trial import TrialState

    from auvctl.evaluation.tuning_history import out_of_space_history

    done = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))
    distinct = {setting_key(t.params) for t in done}
    extra = len(out_of_space_history(study.study_name)) if settings.history else 0
    return len(distinct) + extra


def _train(
    method: str, params: dict[str, Any], trial: Any, s: TuneSettings, log: Callable[[str], None]
) -> tuple[Path, int, float]:
    """Train one trial (resuming its folder if a retry finds it); returns the folder, the
    environment steps reached and the training CPU seconds."""
    from auvctl.commands.train import trainer_module
    from auvctl.evaluation.fingerprint import training_fingerprint
    from auvctl.evaluation.search_space import FAMILY, to_settings
    from auvctl.training.base import StopTraining
    from auvctl.training.runlog import configure
    from auvctl.world.scenarios import SCENARIOS

    sets = to_settings(FAMILY[method] or method, params)
    seed = TRIAL_SEED0 + trial.number
    mod = trainer_module(method)
    steps = trial_budget(s, method)["steps"]
    cfg = configure(mod.default_config(method), seed, tuple(SCENARIOS), steps, sets)
    key = hashlib.sha256(json.dumps([cfg.as_dict(), s.cpu_budget], sort_keys=True).encode())
    out = Path(s.work) / method / f"trial-{key.hexdigest()[:12]}"
    trainer = mod.TRAINER(cfg, out, lambda m: None)
    if (out / "checkpoint.json").exists():
        try:
            trainer.load()
        except Exception:  # a damaged or foreign folder: train anew
            import shutil

            shutil.rmtree(out)
            trainer = mod.TRAINER(cfg, out, lambda m: None)
    cpu0 = time.process_time()

    def report(index: int, steps: int, success: float) -> None:
        trial.report(100.0 * success, index)
        if trial.should_prune():
            import optuna

            raise optuna.TrialPruned
        if s.cpu_budget is not None and time.process_time() - cpu0 >= s.cpu_budget:
            raise StopTraining

    trainer.evaluation_callbacks.append(report)
    try:
        trainer.train()
    except StopTraining:
        trainer.export_policy("policy")
    finally:
        trainer.close()
        trial.set_user_attr("steps", int(trainer.env_steps))
        trial.set_user_attr("train_cpu_s", round(time.process_time() - cpu0, 1))
        trial.set_user_attr("seed", seed)
        trial.set_user_attr("code", training_fingerprint())
    return out, int(trainer.env_steps), time.process_time() - cpu0


def score(method: str, policy: Path, episodes: int) -> dict[str, float]:
    """Success rate, mean rudder (deg) and mission time (s) over successful episodes of
    ``policy`` on the first ``episodes`` tune-eval episodes per scenario (in this process,
    so its CPU time is the trial's)."""
    import numpy as np

    from auvctl.evaluation import runner
    from auvctl.evaluation.registry import resolve
    from auvctl.evaluation.seed_ranges import TUNE_EVAL_BASE
    from auvctl.seeds import episode_seed
    from auvctl.world.scenarios import SCENARIOS, get_scenario

    spec = resolve(method, {"weights": str(policy)})
    rows = []
    for sc in SCENARIOS:
        scen = get_scenario(sc)
        for i in range(episodes):
            seed = episode_seed("train-eval", TUNE_EVAL_BASE, sc, i)
            rows.append(runner.run_episode(runner.EpisodeTask(spec, scen, i, seed)).row)
    for env, ctrl, _ in runner._CACHE.values():  # a new policy every trial: drop the old
        ctrl.close()
        env.close()
    runner._CACHE.clear()
    ok = [r for r in rows if r["success"]]
    return {
        "success": float(np.mean([bool(r["success"]) for r in rows])),
        "rud_deg": float(np.mean([r["rud_tv_deg"] for r in ok])) if ok else float("nan"),
        "time_s": float(np.mean([r["time_s"] for r in ok])) if ok else float("nan"),
    }


def run_trial(study: Any, s: TuneSettings, log: Callable[[str], None]) -> None:
    """One trial of ``study`` (``Study.optimize`` keeps its heartbeat): train, score on
    tune-eval, report."""
    import optuna

    from auvctl.evaluation.search_space import FAMILY, suggest

    method = study.study_name

    def objective(trial: Any) -> float:
        params = suggest(trial, FAMILY[method] or method)
        cpu0 = time.process_time()
        try:
            folder, steps, _ = _train(method, params, trial, s, log)
            m = score(method, folder / "policy", s.episodes)
        finally:
            trial.set_user_attr("cpu_s", round(time.process_time() - cpu0, 1))
        for k, v in m.items():
            trial.set_user_attr(k, v)
        value = objective_value(m["success"], m["rud_deg"], m["time_s"])
        log(
            f"tune: {method} trial {trial.number}: objective {value:.2f} (success "
            f"{100 * m['success']:.1f} %, rudder {m['rud_deg']:.0f} deg, time "
            f"{m['time_s']:.1f} s; {steps} steps, {time.process_time() - cpu0:.0f} CPU s)"
        )
        return value

    def pruned(study: Any, trial: Any) -> None:
        if trial.state == optuna.trial.TrialState.PRUNED:
            log(f"tune: {method} trial {trial.number} pruned at its evaluation "
                f"{max(trial.intermediate_values, default=0)}")  # fmt: skip

    study.optimize(objective, n_trials=1, catch=(), callbacks=[pruned], gc_after_trial=True)


def work_loop(s: TuneSettings, log: Callable[[str], None] = print, loop: int = 0) -> int:
    """Round-robin over the methods until each has ``s.trials`` counted trials; returns the
    trials this loop (number ``loop`` of ``--workers``) ran."""
    studies = {m: open_study(s, m, loop) for m in s.methods}
    t0, ran, tries = time.time(), 0, {}
    while True:
        left = {m: s.trials - counted(st, s) for m, st in studies.items()}
        todo = [m for m in s.methods if left[m] > 0]
        if not todo:
            return ran
        method = min(todo, key=lambda m: (counted(studies[m], s), s.methods.index(m)))
        tries[method] = tries.get(method, 0) + 1
        if tries[method] > 3 * s.trials:  # a sampler that only proposes tried settings
            raise UserError(f"tune: {method}'s sampler proposed {tries[method] - 1} trials here "
                            "without reaching the budget; widen its search space")  # fmt: skip
        run_trial(studies[method], s, log)
        ran += 1
        remaining = sum(max(v, 0) for v in left.values()) - 1
        per = (time.time() - t0) / ran
        log(
            f"tune: {ran} trials run here, {remaining} left over {', '.join(s.methods)}; "
            f"ETA {_hms(per * remaining)} at {_hms(per)} per trial"
        )


def _hms(sec: float) -> str:
    sec = int(max(sec, 0))
    return (
        f"{sec // 3600}h{sec % 3600 // 60:02d}m" if sec >= 3600 else f"{sec // 60}m{sec % 60:02d}s"
    )


def _worker(s: TuneSettings, index: int) -> int:
    """One loop of ``--workers``; its lines carry its index."""
    return work_loop(s, lambda m: print(f"[worker {index}] {m}", flush=True), index)


def run_workers(s: TuneSettings, workers: int, executor: str, address: str | None) -> int:
    """``workers`` loops at once, as local processes or Ray tasks, on the same storage."""
    for m in s.methods:
        open_study(s, m)  # created once, before the loops race to create it
    if executor == "ray":
        try:
            import ray
        except ImportError:
            raise UserError("--executor ray needs Ray: pip install 'auvctl[ray]'") from None
        ray.init(address=address or os.environ.get("RAY_ADDRESS"), ignore_reinit_error=True)
        task = ray.remote(num_cpus=1)(_worker)
        return sum(ray.get([task.remote(s, i) for i in range(workers)]))
    if workers == 1:
        return work_loop(s)
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    with ctx.Pool(workers) as pool:
        return sum(pool.starmap(_worker, [(s, i) for i in range(workers)]))


def register(sp: argparse.ArgumentParser) -> Callable[[argparse.Namespace], int]:
    sp.add_argument(
        "methods", nargs="?", help=f"methods to tune, comma-separated: {', '.join(TUNABLE)}"
    )
    sp.add_argument("--trials", type=int, default=24, help="counted trials per method (24)")
    sp.add_argument("--steps", type=int, default=None, help="environment steps per trial "
                    "(default: the method's training budget)")  # fmt: skip
    sp.add_argument(
        "--fraction",
        default="1",
        metavar="F",
        help="without --steps: train F x the method's own training budget (1); per method: "
        "ppo=0.6,hdao=0.5,capf-td3=0.2",
    )
    sp.add_argument(
        "--cpu-budget",
        type=float,
        default=None,
        metavar="S",
        help="CPU seconds of training per trial (stops earlier than --steps)",
    )
    sp.add_argument(
        "--episodes",
        type=int,
        default=100,
        help="tune-eval episodes per scenario for the objective (100)",
    )
    sp.add_argument("--seed", type=int, default=0, help="the TPE samplers' seed (0)")
    sp.add_argument(
        "--storage",
        default=DEFAULT_STORAGE,
        help=f"SQLite file or database URL ({DEFAULT_STORAGE})",
    )
    sp.add_argument("--work", default="runs/tune", help="trial training folders (runs/tune)")
    sp.add_argument("--workers", type=int, default=1, help="trial loops at once (1)")
    sp.add_argument("--executor", default="process", choices=("process", "ray"))
    sp.add_argument("--ray-address", default=None, help="a Ray cluster (else $RAY_ADDRESS)")
    sp.add_argument(
        "--no-history",
        action="store_true",
        help="do not count the hand-tuned settings of the past (a user's own study)",
    )
    sp.add_argument(
        "--ledger",
        metavar="DIR",
        default=None,
        help="write the tuning ledger of the storage's studies into DIR and stop",
    )
    sp.add_argument(
        "--readme",
        action="append",
        default=[],
        metavar="FILE",
        help="with --ledger: also rewrite FILE's budget block between its markers; repeatable",
    )
    return run


def _check(args: argparse.Namespace) -> tuple[str, ...]:
    if args.readme and args.ledger is None:
        raise UserError("--readme goes with --ledger DIR (the budget table is the ledger's)")
    if args.ledger is not None:
        return ()
    if not args.methods:
        raise UserError(f"name the methods to tune ({', '.join(TUNABLE)}) or give --ledger DIR")
    methods = tuple(dict.fromkeys(m.strip() for m in args.methods.split(",") if m.strip()))
    bad = [m for m in methods if m not in TUNABLE]
    if bad or not methods:
        raise UserError(
            f"cannot tune {bad[0] if bad else args.methods!r}: tunable methods are "
            f"{', '.join(TUNABLE)} (the ablations take hdao's tuned settings)"
        )
    for name, v, lo in (("--trials", args.trials, 1), ("--episodes", args.episodes, 1),
                        ("--workers", args.workers, 1), ("--seed", args.seed, 0)):  # fmt: skip
        if v < lo:
            raise UserError(f"{name} must be at least {lo}")
    if args.steps is not None and args.steps < 1:
        raise UserError("--steps must be at least 1")
    extra = [m for m in parse_fraction(args.fraction) if m not in ("*", *methods)]
    if extra:
        raise UserError(f"--fraction gives a share to {extra[0]}, which this run does not tune")
    if args.cpu_budget is not None and not args.cpu_budget > 0:
        raise UserError("--cpu-budget must be a positive number of seconds")
    return methods


def run(args: argparse.Namespace) -> int:
    methods = _check(args)
    try:
        import optuna  # noqa: F401
    except ImportError:
        raise UserError("auvctl tune needs Optuna: pip install 'auvctl[tune]'") from None
    if args.ledger is not None:
        from auvctl.evaluation.blocks import read_targets, write_targets
        from auvctl.evaluation.tuning_ledger import readme_markdown, write_ledger

        texts = read_targets(args.readme, ("budget",))
        out = Path(args.ledger)
        write_ledger(args.storage, out)
        write_targets(texts, {"budget": readme_markdown(out)}, "tune")
        return 0
    s = TuneSettings(
        methods=methods, trials=args.trials, steps=args.steps,
        fraction=parse_fraction(args.fraction),
        cpu_budget=args.cpu_budget,
        episodes=args.episodes, seed=args.seed, storage=args.storage, work=args.work,
        history=not args.no_history,
    )  # fmt: skip
    ran = run_workers(s, args.workers, args.executor, args.ray_address)
    print(
        f"tune: {ran} trials run; every study has its {s.trials} counted trials "
        f"(auvctl tune --ledger results/tuning --storage {s.storage} writes the ledger)"
    )
    sys.stdout.flush()
    return 0
