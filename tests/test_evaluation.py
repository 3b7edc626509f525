import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import assert_user_error

from auvctl.evaluation import registry
from auvctl.evaluation.compare import CompareSettings, run_compare
from auvctl.evaluation.metrics import Recorder, episode_metrics
from auvctl.evaluation.registry import MethodSpec, MethodUnavailable, resolve
from auvctl.evaluation.runner import EpisodeTask, run_episode
from auvctl.evaluation.stats import (
    bootstrap_mean_ci,
    mcnemar_exact,
    paired_bootstrap_ci,
    wilcoxon_p,
    wilson_interval,
)
from auvctl.seeds import episode_seed
from auvctl.world import get_scenario

FILES = (
    "episodes.csv",
    "summary.csv",
    "paired.csv",
    "timing.csv",
    "run.json",
    "report.md",
    "table4.tex",
    "table5.tex",
    "table6.tex",
    "table_all.tex",
    "fig4_radar.png",
    "fig4_radar.pdf",
    "fig6_trajectories.png",
    "fig6_trajectories.pdf",
)


def _compare(out, workers=1, runs=2, scenarios=("static", "high-speed"), methods=("apf",), **kw):
    s = CompareSettings(
        scenarios=list(scenarios),
        methods=list(methods),
        runs=runs,
        out=out,
        workers=workers,
        progress=False,
        trajectory_runs=1,
        **kw,
    )
    return run_compare(s, log=lambda m: None)


def test_small_compare_writes_every_file(tmp_path):
    res = _compare(tmp_path / "a")
    assert res["episodes_total"] == 4
    for f in FILES:
        assert (tmp_path / "a" / f).stat().st_size > 0, f
    assert (tmp_path / "a" / "trajectories" / "apf" / "static" / "run0000.npz").exists()
    tex = (tmp_path / "a" / "table4.tex").read_text()
    assert "not run here: HDAO, HDAO (paper), HDAO + safety layer, RMPC, C-APF-TD3" in tex
    assert "APF" in (tmp_path / "a" / "table_all.tex").read_text()


@pytest.mark.long
def test_same_seed_byte_identical_and_workers_do_not_matter(tmp_path):
    _compare(tmp_path / "w1", workers=1)
    _compare(tmp_path / "w2", workers=2)
    _compare(tmp_path / "w1b", workers=1)
    for f in ("episodes.csv", "summary.csv", "paired.csv"):
        a = (tmp_path / "w1" / f).read_bytes()
        assert a == (tmp_path / "w2" / f).read_bytes() == (tmp_path / "w1b" / f).read_bytes(), f
    other = tmp_path / "s"
    _compare(other, seed=7)
    assert (other / "episodes.csv").read_bytes() != (tmp_path / "w1" / "episodes.csv").read_bytes()


def test_episode_seeds_are_shared_by_methods_and_kept_apart_by_purpose():
    assert episode_seed("compare", 2026, "static", 3) == episode_seed("compare", 2026, "static", 3)
    seeds = {
        episode_seed("compare", 2026, s, i) for s in ("static", "low-speed") for i in range(50)
    }
    train = {
        episode_seed("train-eval", 2026, s, i) for s in ("static", "low-speed") for i in range(50)
    }
    assert len(seeds) == 100 and not seeds & train
    with pytest.raises(ValueError):
        episode_seed("tuning", 1, "static", 0)


def test_resume_after_sigkill_gives_the_same_files(tmp_path):
    ref = tmp_path / "ref"
    _compare(ref, runs=4, scenarios=("static",))
    out = tmp_path / "killed"
    cmd = [
        sys.executable,
        "-m",
        "auvctl.cli",
        "compare",
        "--scenarios",
        "static",
        "--runs",
        "4",
        "--methods",
        "apf",
        "--out",
        str(out),
        "--workers",
        "1",
        "--trajectories",
        "1",
        "--no-progress",
    ]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ep = out / "episodes.csv"
    deadline = time.time() + 600  # a cold cache compiles first; the loop ends at 2 rows
    while time.time() < deadline:
        if ep.exists() and len(ep.read_text().splitlines()) >= 3:  # header + 2 episodes
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    with ep.open("a") as fh:  # a torn last line, as a kill mid-write would leave
        fh.write("apf,static,3,123,succ")
    rows_before = len(ep.read_text().splitlines())
    assert rows_before < 6  # it really was interrupted
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    for f in ("episodes.csv", "summary.csv"):
        assert (out / f).read_bytes() == (ref / f).read_bytes(), f


def test_a_different_config_in_the_same_folder_is_an_error(tmp_path):
    from auvctl.errors import UserError

    _compare(tmp_path / "c", runs=1, scenarios=("static",))
    with pytest.raises(UserError, match="another configuration or code"):
        _compare(tmp_path / "c", runs=1, scenarios=("static",), seed=99)
    # more runs with the same configuration extend the run instead
    res = _compare(tmp_path / "c", runs=2, scenarios=("static",))
    assert res["episodes_run"] == 1 and res["episodes_total"] == 2


def test_unavailable_methods_are_reported_and_skipped(tmp_path, monkeypatch):
    monkeypatch.setenv("AUVCTL_MODELS", str(tmp_path / "no-models"))  # whatever ships
    lines = []
    s = CompareSettings(
        scenarios=["static"],
        methods=["apf", "ppo"],
        runs=1,
        out=tmp_path / "u",
        workers=1,
        progress=False,
    )
    res = run_compare(s, log=lines.append)
    assert res["episodes_total"] == 1
    assert any(ln.startswith("ppo unavailable") for ln in lines)
    assert "ppo" in res["unavailable"]


def _task(target, scenario="static", seed=5):
    return EpisodeTask(MethodSpec("t", target), get_scenario(scenario), 0, seed)


def test_controller_errors_become_outcomes():
    r = run_episode(_task("fake_controllers:make_raising"))
    assert r.row["outcome"] == "controller_error" and "solver exploded" in r.row["reason"]
    r = run_episode(_task("fake_controllers:make_nans"))
    assert r.row["outcome"] == "controller_error" and "not finite" in r.row["reason"]
    r = run_episode(_task("fake_controllers:make_straight"))
    assert r.row["outcome"] in ("collision", "left_workspace", "timeout", "success")


def test_registry_names_entry_points_and_errors(monkeypatch):
    for name in (
        "rmpc",
        "capf-td3",
        "ppo",
        "hdao",
        "hdao-co",
        "hdao-dcpa",
        "hdao-tcpa",
        "hdao-paper",
        "hdao-dr",
        "apf",
    ):
        assert name in registry.available_methods()
    with pytest.raises(ValueError, match="unknown method"):
        resolve("mpc-9000")
    monkeypatch.setattr(
        registry, "_entry_points", lambda: {"mine": "fake_controllers:make_straight"}
    )
    assert resolve("mine").make().name == "straight"
    with pytest.raises(MethodUnavailable, match="not implemented"):
        MethodSpec("x", "fake_controllers:make_nothing").make()


def test_metrics_on_a_hand_built_trajectory():
    rec = Recorder(10)
    rud = np.radians([0.0, 2.0, -1.0, -1.0, 3.0])
    for k, d in enumerate(rud):
        rec.record(
            {
                "auv_state": np.r_[k * 1.0, 0, 10, 0, 0, 0, 1.0, 0, 0, 0, 0, 0],
                "applied_input": np.array([9.0, 0.0, 0.0]),  # what the controller is told
                "current": np.ones(3),
                "truth": {
                    "applied_input": np.array([4.0, d, 0.0]),
                    "current": np.zeros(3),
                    "min_clearance": 5.0 - k,
                    "cti_max": 0.1 * k,
                },
                "min_clearance": 5.0 - k,
                "cti_max": 0.1 * k,
                "t": 0.1 * k,
            }
        )
    m = episode_metrics(rec, 0.1)
    assert m["rud_tv_deg"] == pytest.approx(2 + 3 + 0 + 4)
    assert m["rud_max_step_deg"] == pytest.approx(4)
    assert m["min_dis_m"] == pytest.approx(1.0) and m["time_s"] == pytest.approx(0.4)
    assert m["path_m"] == pytest.approx(4.0) and m["peak_cti"] == pytest.approx(0.4)
    assert m["energy_j"] == pytest.approx(4 * 4.0 * 1.0 * 0.1)


def test_wilson_and_paired_statistics():
    lo, hi = wilson_interval(5, 10)
    assert lo == pytest.approx(0.2366, abs=1e-4) and hi == pytest.approx(0.7634, abs=1e-4)
    lo, hi = wilson_interval(10, 10)
    assert lo == pytest.approx(0.7225, abs=1e-4) and hi == pytest.approx(1.0)
    assert wilson_interval(0, 10)[0] == 0.0
    a = np.array([1] * 20 + [0] * 5, bool)
    b = np.array([1] * 20 + [1] * 5, bool)
    assert mcnemar_exact(a, b) == pytest.approx(0.0625)
    assert mcnemar_exact(a, a) == 1.0
    x = np.arange(30.0)
    assert wilcoxon_p(x + 5, x) < 1e-5 and bootstrap_mean_ci(x, seed=1) == bootstrap_mean_ci(
        x, seed=1
    )
    mean, lo, hi = paired_bootstrap_ci(x + 2, x)
    assert mean == pytest.approx(2) and lo == pytest.approx(2) and hi == pytest.approx(2)


@pytest.mark.parametrize(
    "args",
    [
        ["compare", "--methods", "nope"],
        ["compare", "--scenarios", "deep-sea"],
        ["compare", "--runs", "0"],
        ["compare", "--runs", "many"],
        ["compare", "--out", "/proc/forbidden/dir", "--methods", "apf", "--runs", "1"],
        ["compare", "--executor", "slurm", "--methods", "apf", "--runs", "1"],
        ["report", "/nonexistent/folder"],
    ],
)
def test_compare_bad_input_one_line_exit_2(args, tmp_path):
    assert_user_error(args, tmp_path)


def test_report_regenerates_from_episodes(tmp_path):
    out = tmp_path / "r"
    _compare(out, runs=2, scenarios=("static",))
    before = (out / "summary.csv").read_bytes()
    for f in ("summary.csv", "table4.tex", "report.md", "fig4_radar.png"):
        (out / f).unlink()
    from auvctl.cli import main

    assert main(["report", str(out)]) == 0
    assert (out / "summary.csv").read_bytes() == before
    assert (out / "fig4_radar.png").exists() and (out / "report.md").exists()


@pytest.mark.long
def test_ray_executor_matches_process_pool(tmp_path):
    pytest.importorskip("ray")
    import ray

    _compare(tmp_path / "p", runs=2, scenarios=("static",))
    try:
        _compare(tmp_path / "ray", runs=2, scenarios=("static",), executor="ray", workers=2)
    finally:
        if ray.is_initialized():
            ray.shutdown()
    assert (tmp_path / "ray" / "episodes.csv").read_bytes() == (
        tmp_path / "p" / "episodes.csv"
    ).read_bytes()
    assert not ray.is_initialized()


def test_results_from_other_code_never_mix(tmp_path, monkeypatch):
    from auvctl.errors import UserError
    from auvctl.evaluation import compare

    _compare(tmp_path / "k", runs=1, scenarios=("static",))
    monkeypatch.setattr(compare, "code_fingerprint", lambda: "0123456789abcdef")
    with pytest.raises(UserError, match="another configuration or code"):
        _compare(tmp_path / "k", runs=1, scenarios=("static",))


_PROBE = """
import importlib, json, sys
from pathlib import Path
from auvctl.evaluation.conditions import combine
from auvctl.evaluation.registry import resolve
from auvctl.evaluation.runner import EpisodeTask, run_episode
from auvctl.world.scenarios import get_scenario
degraded = dict(mismatch={"level": 0.2}, current_knowledge={"mode": "estimate"},
                sonar={"mode": "sonar"}, faults={"delay": 0.2, "stuck_fin": True,
                "stuck_onset": (0.0, 1.0), "thrust_scale": (0.6, 0.9)})
worlds = [get_scenario("low-speed").with_overrides(time_limit=2.0),
          get_scenario("high-speed").with_overrides(time_limit=2.0, **degraded),
          get_scenario("static").with_overrides(time_limit=2.0, **combine("cmems-scs")[1])]
for sc in worlds:
    for m in ("apf", "rmpc", "capf-td3", "ppo", "hdao", "hdao-dr"):
        run_episode(EpisodeTask(resolve(m), sc, 0, 1))
loaded = {Path(m.__file__).resolve() for m in list(sys.modules.values())
          if getattr(m, "__file__", None)}
from auvctl.evaluation.fingerprint import source_files
files = {f.resolve(): key for key, f in source_files()}
print(json.dumps(sorted(files[f] for f in loaded if f in files)))
"""


def test_the_code_fingerprint_covers_every_module_an_episode_imports():
    """A module outside the fingerprint (fingerprint.NOT_IN_EPISODES) is never imported
    by an episode of any kind of method, nominal or degraded, and every entry names a
    source file."""
    import json

    from auvctl.evaluation.fingerprint import LABEL_ONLY, NOT_IN_EPISODES, source_files

    out = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True,
                         check=True, timeout=600).stdout  # fmt: skip
    seen = json.loads(out.splitlines()[-1])
    assert "auvctl.evaluation/runner.py" in seen and "auvctl/env/engine.py" in seen
    assert "auvctl/world/sonar.py" in seen and "auvctl/model/mismatch.py" in seen
    assert sorted((NOT_IN_EPISODES - LABEL_ONLY) & set(seen)) == []
    assert LABEL_ONLY <= set(seen)  # the version module is there, and holds only the label
    version = dict(source_files())["auvctl/_version.py"].read_text()
    assert version.count("=") == 1 and "__version__ = " in version
    assert NOT_IN_EPISODES <= {key for key, _ in source_files()}


def test_results_from_other_weights_are_never_mixed(tmp_path, monkeypatch):
    import dataclasses

    from auvctl.errors import UserError
    from auvctl.hdao.config import METHOD_CONFIGS
    from auvctl.hdao.trainer import Trainer

    for seed in (0, 1):
        cfg = dataclasses.replace(
            METHOD_CONFIGS["ppo"],
            scenarios=("static",),
            envs_per_scenario=1,
            rollout=64,
            batch_size=32,
            epochs=1,
            eval_every=10**6,
            eval_episodes=1,
            seed=seed,
        )
        run = tmp_path / f"run{seed}"
        Trainer(cfg, run, log=lambda m: None).train(total_steps=320)
        (tmp_path / f"m{seed}" / "ppo").mkdir(parents=True)
        for ext in ("json", "safetensors"):
            (tmp_path / f"m{seed}" / "ppo" / f"policy.{ext}").write_bytes(
                (run / f"policy.{ext}").read_bytes()
            )
    monkeypatch.setenv("AUVCTL_MODELS", str(tmp_path / "m0"))
    _compare(tmp_path / "c", runs=1, scenarios=("static",), methods=("ppo",))
    monkeypatch.setenv("AUVCTL_MODELS", str(tmp_path / "m1"))
    with pytest.raises(UserError, match="other weights"):
        _compare(tmp_path / "c", runs=1, scenarios=("static",), methods=("ppo",))


def test_a_cell_without_successes_prints_dashes():
    from auvctl.evaluation.report import _md_cell

    nan = float("nan")
    r = {"collisions": 3, "avoid_pct": 0.0, "avoid_lo": 0.0, "avoid_hi": 56.0,
         "time_s_mean": nan, "min_dis_m_mean": nan, "rud_tv_deg_mean": nan}  # fmt: skip
    assert _md_cell(r) == "0 [0, 56] / - / - / -"


def test_report_html_3d_view(tmp_path):
    pytest.importorskip("plotly")
    from auvctl.cli import main

    out = tmp_path / "h"
    assert main(["compare", "--methods", "apf", "--scenarios", "static", "--runs", "1",
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 0  # fmt: skip
    assert main(["report", str(out), "--html"]) == 0
    html = (out / "trajectories_3d.html").read_text()
    assert "plotly" in html and "APF" in html
    # offline: the script beside the page, nothing from a CDN
    assert 'src="plotly.min.js"' in html and "cdn.plot.ly" not in html
    assert (out / "plotly.min.js").stat().st_size > 100_000
