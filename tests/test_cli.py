import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import assert_user_error, assert_user_error_here

from auvctl.cli import main
from auvctl.commands.simulate import COLUMNS


def _run(*args):
    return subprocess.run(
        [sys.executable, "-m", "auvctl.cli", *args], capture_output=True, text=True, timeout=120
    )


def test_help_lists_commands(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for cmd in (
        "simulate",
        "bench",
        "params",
        "demo",
        "scenarios",
        "compare",
        "report",
        "train",
        "plot",
    ):
        assert cmd in out


def test_simulate_round_trip(tmp_path):
    from auvctl.model import AUVModel, initial_state, remus100_parameters
    from auvctl.sim import Simulator

    out = tmp_path / "run.csv"
    rc = main(
        [
            "simulate",
            "--thrust",
            "3.86",
            "--rudder",
            "4",
            "--stern",
            "-1",
            "--duration",
            "5",
            "--u0",
            "1.54",
            "--set",
            "B=299",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    header = out.read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (51, 13)
    assert np.allclose(data[:, 0], np.arange(51) * 0.1)
    sim = Simulator(AUVModel(remus100_parameters(B=299.0)))
    u = np.array([3.86, np.radians(4), np.radians(-1)])
    sim.reset(initial_state(u0=1.54), u0=u)
    for _ in range(50):
        sim.step(u)
    assert np.array_equal(data[-1, 1:], sim.x[0])


def _sim(**kw):
    """``auvctl simulate`` arguments: defaults overridden by ``kw`` (None drops one)."""
    opts = {"thrust": "3", "rudder": "0", "stern": "0", "duration": "1", "out": "a.csv"}
    opts.update(kw)
    return ["simulate", *[x for k, v in opts.items() if v is not None for x in (f"--{k}", v)]]


@pytest.mark.parametrize(
    "args",
    [
        _sim(rudder=None, stern=None, duration=None, out=None),  # missing arguments
        _sim(thrust="x"),
        _sim(thrust="30"),
        _sim(rudder="20"),
        _sim(duration="-1"),
        _sim(thrust="nan"),
        _sim(out="/nonexistent/dir/a.csv"),
        [*_sim(), "--set", "Bx=1"],
        [*_sim(), "--set", "B"],
        ["bench", "nothing"],
        ["bench", "sim", "--readme", "README.md"],  # a table needs its bench file (--out)
        ["nocommand"],
    ],
)
def test_bad_input_one_line_exit_2(args, tmp_path):
    assert_user_error(args, tmp_path)


def test_bench_sim_json():
    p = _run("bench", "sim", "--json", "--quick")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["single_step_us"] > 0
    assert set(data["batched_steps_per_s"]) == {"1", "64", "1024"}
    assert all(v > 0 for v in data["batched_steps_per_s"].values())


def test_bench_env_json():
    p = _run("bench", "env", "--json", "--quick")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["env_step_us"] > 0 and data["gym_step_us"] > 0
    assert set(data["batched_env_steps_per_s"]) == {"64", "1024"}


def test_scenarios_lists_every_scenario(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    for name in ("static", "low-speed", "high-speed"):
        assert f"{name}:" in out
    assert "sensing_range" in out and "obstacles.speed" in out
    assert main(["scenarios", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["high-speed"]["obstacles"]["speed"] == [0.8, 1.5]


def test_params_json(capsys):
    assert main(["params", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["B"]["value"] == 306.0 and data["B"]["unit"] == "N"


def test_demo_writes_files(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path)]) == 0
    for f in ("turning_circles.csv", "turning_circles.png", "turning_circles.pdf"):
        assert (tmp_path / f).stat().st_size > 0


@pytest.mark.slow  # 18 s of training; make bench writes the same figures into results/bench.json
def test_bench_train_json():
    p = _run("bench", "train", "--json", "--quick")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data["ppo"]["env_steps_per_s"] > 0 and data["ppo"]["decision_us"] > 0
    assert data["ppo_env_steps_per_s"] == data["ppo"]["env_steps_per_s"]
    assert data["hdao_env_steps_per_s"] > 0
    # under the safety layer a decision adds the threat check and the fallback
    assert data["hdao"]["shielded_us"] > 0


SIM = ["simulate", "--thrust", "3", "--rudder", "0", "--stern", "0", "--duration", "10"]


@pytest.mark.parametrize(
    "args, match",
    [
        (["--dt", "1e-300"], "--dt"),
        (["--duration", "1e9"], "steps"),
        (["--set", "B=-1"], "B (buoyancy"),
        (["--set", "W=0"], "W (weight"),
        (["--u0", "-1"], "--u0"),
    ],
)
def test_simulate_refuses_implausible_values(tmp_path, args, match):
    out = tmp_path / "x.csv"
    assert_user_error_here([*SIM, *args, "--out", str(out)], tmp_path, match=match)
    assert not out.exists()


@pytest.mark.parametrize(
    "args, match",
    [
        (["--seed", "-1"], "0 or more"),
        (["--runs", "1000000"], "more than 10000"),
        (["--executor", "foo"], "unknown --executor"),
    ],
)
def test_compare_checks_every_argument_before_writing(tmp_path, args, match):
    out = tmp_path / "never"
    assert_user_error_here(["compare", "--methods", "apf", *args, "--out", str(out)], tmp_path,
                           match=match)  # fmt: skip
    assert not out.exists()


def test_compare_refuses_the_current_folder(tmp_path):
    assert_user_error(["compare", "--methods", "apf", "--out", ""], tmp_path, match="--out")
    assert list(tmp_path.iterdir()) == []


def test_scenario_time_limit_must_be_positive():
    from auvctl.env.config import make_config

    with pytest.raises(ValueError, match="time_limit must be a positive number"):
        make_config("static", time_limit=-1)


def test_bench_train_refuses_an_unknown_setting(tmp_path):
    assert_user_error(["bench", "train", "--set", "nope=1"], tmp_path, match="unknown training")


def test_compare_passes_method_options(tmp_path):
    import json as js

    out = tmp_path / "o"
    base = ["compare", "--workers", "1", "--methods", "apf", "--scenarios", "static", "--runs", "1",
            "--trajectories", "0", "--no-progress"]  # fmt: skip
    assert main([*base, "--method-option", "apf.k_rep=9.5", "--out", str(out)]) == 0
    meta = js.loads((out / "run.json").read_text())
    assert meta["method_options"] == {"apf": {"k_rep": 9.5}}
    assert_user_error([*base, "--method-option", "apf.warp=1", "--out", str(tmp_path / "a")],
                      tmp_path, match="--method-option for apf")  # fmt: skip
    assert_user_error([*base, "--method-option", "rmpc.horizon=3", "--out", str(tmp_path / "b")],
                      tmp_path, match="rmpc is not among --methods")  # fmt: skip
    assert_user_error([*base, "--method-option", "k_rep=3", "--out", str(tmp_path / "c")],
                      tmp_path, match="METHOD.KEY=VALUE")  # fmt: skip


HEAVY = ("scipy", "matplotlib", "torch", "pandas", "numba", "casadi", "stable_baselines3",
         "auvctl.evaluation.report")  # fmt: skip


@pytest.mark.parametrize("command", [None, *__import__("auvctl.cli").cli.COMMANDS])
def test_help_imports_nothing_heavy(command):
    """`auvctl --help` and `auvctl COMMAND --help` register only what they show: no
    scipy, matplotlib, torch, ... (checked in sys.modules of a fresh interpreter)."""
    argv = ["--help"] if command is None else [command, "--help"]
    code = (
        "import sys\nfrom auvctl.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        f"print('heavy:', [m for m in {HEAVY!r} if m in sys.modules])"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "usage:" in p.stdout
    assert p.stdout.splitlines()[-1] == "heavy: []", f"{argv}: {p.stdout.splitlines()[-1]}"


def test_every_command_is_registered_when_named(capsys):
    from auvctl.cli import COMMANDS, build_parser

    for name in COMMANDS:
        _, runners = build_parser([name])
        assert list(runners) == [name]
    _, runners = build_parser(None)
    assert list(runners) == list(COMMANDS)
