"""The robustness tier: sweeps, their folders, the tables, the command."""

import csv
import json

import pytest
from conftest import assert_user_error

from auvctl.cli import main
from auvctl.errors import UserError
from auvctl.evaluation.robustness import SWEEPS, level_folder, parse_sweep


def test_levels_that_change_nothing_share_the_nominal_folder(tmp_path):
    for sw in SWEEPS.values():
        folders = [level_folder(tmp_path, sw, i) for i in range(len(sw.levels))]
        assert folders[0] == tmp_path / "nominal"  # every built-in sweep starts at nominal
        assert len(set(folders)) == len(folders)
        assert all(f.parent.name == sw.name for f in folders[1:])


def test_custom_sweeps_parse_and_check_their_values():
    sw = parse_sweep("faults.delay=0,0.3")
    assert sw.levels == (0.0, 0.3) and sw.overrides(0.3) == {"faults": {"delay": 0.3}}
    assert parse_sweep("faults.thrust_scale=1,0.5").levels[1] == (0.5, 0.5)
    assert parse_sweep("current_knowledge.mode=truth,none").levels == ("truth", "none")
    with pytest.raises(UserError, match=r"cannot sweep faults\.nonsense"):
        parse_sweep("faults.nonsense=1,2")
    assert parse_sweep("k_max=8,12").levels == (8, 12)  # whole numbers stay ints
    assert parse_sweep("obstacles.count=4,8").levels == ((4, 4), (8, 8))
    for bad, why in (
        ("k_max=8.5", "whole number"),
        ("obstacles.count=-1", "low <= high"),
        ("name=foo", "cannot sweep name"),
        ("box.x=1", "cannot sweep box"),
        ("faults.delay=0.25", "whole number of 0.1 s steps"),
        ("faults.stuck_fin=maybe", "true or false"),
        ("faults.delay=../x", "letters, digits"),
    ):
        with pytest.raises(UserError, match=why):
            parse_sweep(bad)
    with pytest.raises(UserError, match="delay must be between"):
        parse_sweep("faults.delay=0,-4")
    with pytest.raises(UserError, match="KEY=V1,V2"):
        parse_sweep("faults.delay")


@pytest.mark.long
def test_robustness_runs_levels_and_writes_the_tables(tmp_path, capsys):
    out = tmp_path / "rob"
    args = ["robustness", "--methods", "apf,rmpc", "--scenarios", "static", "--runs", "1",
            "--sweeps", "actuator-delay", "--sweep", "faults.fin_rate_scale=1,0.2",
            "--out", str(out), "--workers", "1"]  # fmt: skip
    assert main(args) == 0
    assert (out / "nominal" / "episodes.csv").exists()
    assert (out / "actuator-delay" / "0.6" / "episodes.csv").exists()
    assert (out / "faults.fin_rate_scale" / "0.2" / "episodes.csv").exists()
    meta = json.loads((out / "actuator-delay" / "0.4" / "run.json").read_text())
    assert meta["condition"] == "faults.delay=0.4" and meta["base_seed"] == 4242
    rows = list(csv.DictReader((out / "robustness.csv").open()))
    assert len(rows) == 2 * (4 + 2)  # methods x levels
    paired = list(csv.DictReader((out / "robustness_paired.csv").open()))
    assert len(paired) == 4 + 2 and {p["reference"] for p in paired} == {"rmpc"}
    assert {r["sweep"] for r in rows} == {"actuator-delay", "faults.fin_rate_scale"}
    assert (out / "robustness.png").exists() and "## actuator-delay" in (
        out / "robustness.md"
    ).read_text()
    before = (out / "robustness.csv").read_text()
    assert main([*args, "--report-only"]) == 0  # the same tables from the same folders
    assert (out / "robustness.csv").read_text() == before
    # another sweep into the same folder: the report keeps every built-in sweep run there
    # (a custom one when given again), and two training seeds get the across-seeds table
    more = ["robustness", "--methods", "apf,hdao-seed0,hdao-seed1", "--scenarios", "static",
            "--runs", "1", "--sweeps", "thrust", "--out", str(out), "--workers", "1"]  # fmt: skip
    assert main(more) == 0
    rows = list(csv.DictReader((out / "robustness.csv").open()))
    assert {r["sweep"] for r in rows} == {"actuator-delay", "thrust"}
    md = (out / "robustness.md").read_text()
    assert "## Across training seeds" in md and "### thrust" in md
    assert "| HDAO (2 seeds) |" in md


def test_robustness_bad_input_is_one_line(tmp_path):
    base = ["robustness", "--methods", "apf", "--out", str(tmp_path / "o")]
    assert_user_error([*base, "--sweeps", "typhoon"], tmp_path, match="unknown sweep")
    assert_user_error([*base, "--sweep", "faults.delay=abc"], tmp_path, match="faults.delay")
    assert_user_error([*base, "--report-only"], tmp_path, match="holds no robustness runs")


def test_robustness_marks_are_holm_adjusted_within_a_sweep_and_three_valued():
    from auvctl.evaluation.robustness_report import holm_within_sweeps

    rows = [{"sweep": "s", "level": str(i), "method": "m", "success_diff_pct": d, "p": p}
            for i, (d, p) in enumerate([(5.0, 0.01), (-5.0, 0.012), (3.0, 0.06)])]  # fmt: skip
    rows.append({"sweep": "t", "level": "0", "method": "m", "success_diff_pct": 2.0, "p": 0.04})
    out = holm_within_sweeps(rows)
    assert [r["verdict"] for r in out] == ["better", "worse", "inconclusive", "better"]
    assert out[0]["p_holm"] == pytest.approx(0.03) and out[3]["p_holm"] == pytest.approx(0.04)


def test_the_report_names_the_levels_it_lacks(tmp_path):
    """A level with no complete folder (never run, or interrupted) is named, not reported."""
    from auvctl.evaluation.robustness import SWEEPS, level_folder
    from auvctl.evaluation.robustness_report import missing_levels

    sweeps = list(SWEEPS.values())
    every = [f"{sw.name} {lab}" for sw in sweeps for lab in sw.labels]
    assert missing_levels(tmp_path, sweeps) == every
    half = level_folder(tmp_path, sweeps[0], 1)
    half.mkdir(parents=True)
    (half / "run.json").write_text('{"runs": 2, "scenarios": {"static": {}}, "methods": ["apf"]}')
    assert missing_levels(tmp_path, sweeps) == every  # a run.json alone is not a level
