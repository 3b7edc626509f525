"""auvctl tune: the declared spaces, the hand-tuned history, the objective, and a study that
resumes."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from auvctl.evaluation import search_space as ss
from auvctl.evaluation.blocks import MARKERS
from auvctl.evaluation.tune import objective_value


@pytest.mark.parametrize("method", ["ppo", "hdao", "capf-td3"])
def test_the_defaults_are_a_point_of_the_space_and_map_to_todays_settings(method):
    from auvctl.commands.train import trainer_module

    cfg = trainer_module(method).default_config(method).as_dict()
    params = ss.default_params(method)
    assert all(p.contains(params[p.name]) for p in ss.space(method))
    for key, value in ss.to_settings(method, params).items():
        have = cfg[key]
        assert (list(have) if isinstance(have, tuple) else have) == value, key


def test_every_knob_has_a_reason_and_a_sane_range():
    for family, params in ss.SPACES.items():
        for p in params:
            assert len(p.reason) > 20, (family, p.name)
            assert p.choices if p.kind == "categorical" else p.low < p.high


def test_ablations_take_hdaos_settings_and_hdao_paper_is_untuned():
    assert {m for m, f in ss.FAMILY.items() if f == "hdao"} == {
        "hdao", "hdao-co", "hdao-dcpa", "hdao-tcpa", "hdao-dr"}  # fmt: skip
    assert ss.FAMILY["hdao-paper"] is None


def test_every_trainable_method_gets_its_familys_tuned_settings():
    from auvctl.commands.train import TRAINERS
    from auvctl.evaluation.tuning_ledger import tuned_settings

    best = {"hdao": {"trial": 3, "settings": {"subgoal_lead": 32.0}}, "ppo": None}
    tuned = tuned_settings(best)
    assert set(tuned) == set(TRAINERS)
    for m in ("hdao", "hdao-co", "hdao-dcpa", "hdao-tcpa", "hdao-dr"):
        assert tuned[m] == {"from": "hdao", "trial": 3, "settings": {"subgoal_lead": 32.0}}
    assert tuned["hdao-paper"]["settings"] == {} and tuned["hdao-paper"]["from"] is None
    assert tuned["ppo"] is None and tuned["capf-td3"] is None  # no complete trial yet


def test_the_history_is_checked_against_the_spaces_and_counts_against_the_budget():
    from auvctl.evaluation.tuning_history import in_space_history, out_of_space_history

    inside = in_space_history("hdao")
    assert {e["params"]["subgoal_lead"] for e in inside} >= {8.0, 16.0, 32.0, 128.0}
    assert all(set(e["params"]) == {p.name for p in ss.space("hdao")} for e in inside)
    assert len(out_of_space_history("hdao")) >= 5 and not out_of_space_history("capf-td3")
    assert len(inside) + len(out_of_space_history("hdao")) + 1 < 24  # room for the sampler


def test_the_objective_is_success_first_with_rudder_and_time_as_tie_breaks():
    one_episode = 100.0 / 300
    better = objective_value(0.9 + 1 / 300, 300.0, 90.0)
    assert better > objective_value(0.9, 0.0, 0.0)  # one episode beats any tie-break
    assert objective_value(0.9, 100.0, 40.0) > objective_value(0.9, 120.0, 40.0)
    assert objective_value(0.0, math.nan, math.nan) == 0.0
    assert one_episode > 1e-3 * 330


def test_the_readme_budget_block_is_the_committed_ledgers(monkeypatch):
    """The README's budget table is what `make ledger` writes from results/tuning."""
    from auvctl.evaluation.blocks import block
    from auvctl.evaluation.tuning_ledger import readme_markdown

    root = Path(__file__).resolve().parents[1]
    monkeypatch.chdir(root)  # the block's link is relative to the clone, as make ledger writes it
    want = readme_markdown(Path("results/tuning"))
    assert block((root / "README.md").read_text(), "budget") == want, "run make ledger"


def test_bad_arguments_are_one_line(tmp_path, capsys):
    from auvctl.cli import main

    for args, msg in ((["tune", "hdao-co"], "ablations take hdao's"),
                      (["tune", "ppo", "--trials", "0"], "--trials"),
                      (["tune", "ppo", "--cpu-budget", "nan"], "--cpu-budget"),
                      (["tune", "ppo", "--fraction", "0"], "--fraction"),
                      (["tune", "ppo", "--readme", "README.md"], "--readme goes with"),
                      (["tune"], "name the methods")):  # fmt: skip
        assert main([*args, "--storage", str(tmp_path / "s.db")]) == 2
        err = capsys.readouterr().err
        assert msg in err and "Traceback" not in err


def test_fraction_per_method_and_a_study_keeps_its_trial_budget(tmp_path):
    pytest.importorskip("optuna")
    pytest.importorskip("torch")  # the trainers' default budgets
    from auvctl.commands.train import trainer_module
    from auvctl.errors import UserError
    from auvctl.evaluation.tune import TuneSettings, open_study, parse_fraction, trial_budget

    frac = parse_fraction("0.5, capf-td3=0.3")
    assert frac == {"*": 0.5, "capf-td3": 0.3}
    for bad in ("ppo=x", "hdao-co=0.5", "ppo=0", ",", "=0.5", "ppo=0.5,ppo=0.3", "0.5,0.4"):
        with pytest.raises(UserError, match="--fraction"):
            parse_fraction(bad)
    s = TuneSettings(methods=("ppo", "capf-td3"), fraction=frac, storage=str(tmp_path / "s.db"))
    for method, share in (("ppo", 0.5), ("capf-td3", 0.3)):
        total = trainer_module(method).default_config(method).total_steps
        assert trial_budget(s, method)["steps"] == round(share * total)
    assert open_study(s, "ppo").user_attrs["budget"] == trial_budget(s, "ppo")
    open_study(s, "ppo")  # the same budget resumes
    other = TuneSettings(methods=("ppo",), fraction={"*": 0.4}, storage=s.storage)
    with pytest.raises(UserError, match=r"trains 5000000 steps a trial \(no CPU cut"):
        open_study(other, "ppo")
    # a study made before budgets were recorded: its budget from its settings, kept from now
    import optuna

    legacy = optuna.create_study(study_name="capf-td3", storage=f"sqlite:///{s.storage}")
    legacy.set_user_attr("settings", {"steps": None, "fraction": 0.5, "cpu_budget": None,
                                      "episodes": 100})  # fmt: skip
    with pytest.raises(UserError, match=r"capf-td3 study .* trains 250000 steps"):
        open_study(s, "capf-td3")  # asks 0.3 of its budget
    half = TuneSettings(methods=("capf-td3",), fraction={"*": 0.5}, storage=s.storage)
    assert open_study(half, "capf-td3").user_attrs["budget"]["steps"] == 250_000


@pytest.mark.slow
def test_a_study_runs_resumes_and_writes_its_ledger(tmp_path):
    pytest.importorskip("optuna")
    from auvctl.cli import main

    common = ["--steps", "1", "--episodes", "1", "--storage", str(tmp_path / "s.db"),
              "--work", str(tmp_path / "work")]  # fmt: skip
    assert main(["tune", "ppo", "--trials", "2", *common]) == 0
    assert main(["tune", "ppo", "--trials", "3", *common]) == 0  # resumes: one more trial
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{MARKERS['budget'][0]}\nold\n{MARKERS['budget'][1]}\ntail\n")
    ledger = ["tune", "--ledger", str(tmp_path / "ledger"), *common[4:6]]
    assert main([*ledger, "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "old" not in text and "| ppo | 3 |" in text and text.endswith("tail\n")
    rows = (tmp_path / "ledger" / "trials.csv").read_text().splitlines()
    states = [r.split(",")[2] for r in rows[1:]]
    assert states.count("complete") == 3 and "history" not in states  # ppo: in-space only
    budget = (tmp_path / "ledger" / "budget.csv").read_text().splitlines()[1].split(",")
    assert budget[0] == "ppo" and int(budget[1]) == 3
    best = json.loads((tmp_path / "ledger" / "best.json").read_text())
    assert "lr_actor" in best["ppo"]["settings"]
    assert (tmp_path / "ledger" / "objective.png").stat().st_size > 0
    assert (tmp_path / "ledger" / "study.db").exists()
    assert "| 1 |" in (tmp_path / "ledger" / "budget.md").read_text().split("\n")[2]  # one code
    tuned = json.loads((tmp_path / "ledger" / "tuned.json").read_text())
    assert tuned["ppo"]["settings"] == best["ppo"]["settings"] and tuned["hdao"] is None


def test_the_budget_table_says_which_methods_the_pruner_cannot_reach():
    """A method whose finished trials report fewer evaluations than the pruner's warm-up
    is marked never pruned, so the asymmetry of the budgets is visible in the ledger."""
    from auvctl.evaluation.tune import PRUNE_FROM
    from auvctl.evaluation.tuning_ledger import budget_markdown, budget_row

    def rows(evaluations: int) -> list[dict]:
        return [{"state": "complete", "source": "tpe", "cpu_s": 10.0, "code": "c", "params": "{}",
                 "steps": 1, "evaluations": evaluations}]  # fmt: skip

    few, many = budget_row("td3", rows(PRUNE_FROM - 1), 1), budget_row("ppo", rows(9), 1)
    assert (few["evaluations"], many["evaluations"]) == (PRUNE_FROM - 1, 9)
    table = budget_markdown([few, many]).splitlines()
    assert "(never pruned)" in table[2] and "(never pruned)" not in table[3]


@pytest.mark.filterwarnings("ignore:Heartbeat of storage")
def test_parallel_and_resumed_loops_propose_their_own_settings_repeatably(tmp_path):
    """Trial loops seeded alike would propose the same settings twice (two workers, or a
    resumed loop redrawing its first samples); each loop's proposals are its own, and the
    same loop on the same history proposes the same."""
    pytest.importorskip("optuna")
    pytest.importorskip("torch")  # the trainers' default budgets
    from auvctl.evaluation.search_space import suggest
    from auvctl.evaluation.tune import TuneSettings, open_study

    def proposal(name: str, loop: int) -> dict:
        s = TuneSettings(methods=("capf-td3",), storage=str(tmp_path / f"{name}.db"),
                         history=False)  # fmt: skip
        study = open_study(s, "capf-td3", loop)
        study.tell(study.ask(), 1.0)  # the enqueued defaults
        return suggest(study.ask(), "capf-td3")

    assert proposal("a", 0) == proposal("b", 0)
    assert proposal("c", 1) != proposal("d", 0)


def test_a_setting_tried_again_counts_once(tmp_path):
    optuna = pytest.importorskip("optuna")
    from auvctl.evaluation.tune import TuneSettings, counted

    s = TuneSettings(methods=("ppo",), history=False, storage=str(tmp_path / "s.db"))
    study = optuna.create_study(storage=f"sqlite:///{s.storage}", study_name="ppo")
    dist = {"lr": optuna.distributions.FloatDistribution(1e-4, 1e-3)}
    for lr in (3e-4, 3e-4, 5e-4):
        study.add_trial(optuna.trial.create_trial(params={"lr": lr}, distributions=dist, value=1))
    assert counted(study, s) == 2


def test_a_ledger_of_a_foreign_study_is_one_line_and_writes_nothing(tmp_path):
    optuna = pytest.importorskip("optuna")
    from auvctl.errors import UserError
    from auvctl.evaluation.tuning_ledger import write_ledger

    storage = tmp_path / "s.db"
    optuna.create_study(storage=f"sqlite:///{storage}", study_name="zzz").optimize(
        lambda t: t.suggest_float("x", 0, 1), n_trials=1
    )
    with pytest.raises(UserError, match="'zzz' is not one auvctl tune wrote"):
        write_ledger(str(storage), tmp_path / "ledger")
    assert not (tmp_path / "ledger").exists()
