"""The committed results, the README's reproduction block, the claims, held-out runs."""

import shutil
from pathlib import Path

import pytest
from conftest import assert_user_error

from auvctl.evaluation.compare import CompareSettings, run_compare
from auvctl.evaluation.episodes import row_checksum
from auvctl.evaluation.reproducibility import compare_episode_files
from auvctl.evaluation.reproduction import (
    Episodes,
    _beats,
    claim_hdao_always_avoids,
    readme_block,
    update_readme,
)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
REGENERATED = ("summary.csv", "paired.csv", "table4.tex", "table5.tex", "table6.tex",
               "table_all.tex")  # fmt: skip


def _copy_inputs(src: Path, dst: Path) -> None:
    dst.mkdir(parents=True)
    for f in ("episodes.csv", "run.json", "timing.csv"):
        shutil.copy(src / f, dst / f)
    if (src / "trajectories").is_dir():
        shutil.copytree(src / "trajectories", dst / "trajectories")


@pytest.mark.long
def test_report_regenerates_the_committed_results(tmp_path):
    """`auvctl report results/` from the committed episodes.csv gives the committed tables."""
    assert (RESULTS / "episodes.csv").exists(), "results/ is not committed (make results)"
    out = tmp_path / "results"
    _copy_inputs(RESULTS, out)
    for d in sorted((RESULTS / "heldout").glob("*/episodes.csv")):
        _copy_inputs(d.parent, out / "heldout" / d.parent.name)
    assert (RESULTS / "seeds" / "episodes.csv").exists(), "the across-seed run is committed"
    _copy_inputs(RESULTS / "seeds", out / "seeds")
    from auvctl.cli import main

    assert main(["report", str(out)]) == 0
    assert "Across training seeds" in (out / "reproduction.md").read_text()
    for f in (*REGENERATED, "report.md", "reproduction.md"):
        assert (out / f).read_bytes() == (RESULTS / f).read_bytes(), f
    for d in sorted((RESULTS / "heldout").glob("*/summary.csv")):
        got = out / "heldout" / d.parent.name / "summary.csv"
        assert got.read_bytes() == d.read_bytes(), d


def test_the_results_page_shows_the_committed_reproduction_tables():
    text = (ROOT / "docs" / "results.md").read_text()
    generated = (RESULTS / "reproduction.md").read_text().split("\n\n", 1)[1]
    assert readme_block(text) == generated, "run `auvctl report results --readme docs/results.md`"


def test_update_readme_replaces_only_the_block():
    from auvctl.evaluation.reproduction import END, START

    text = f"intro\n{START}\nold\n{END}\nrest\n"
    new = update_readme(text, "new table\n")
    assert new == f"intro\n{START}\nnew table\n{END}\nrest\n"
    assert readme_block(new) == "new table\n"
    with pytest.raises(ValueError, match="markers"):
        update_readme("no markers", "x")


def _rows(rates: dict[str, float], n: int = 60) -> list[dict]:
    rows = []
    for m, rate in rates.items():
        for s in ("static", "low-speed", "high-speed"):
            for i in range(n):
                ok = i < round(rate * n)
                rows.append(
                    {"method": m, "scenario": s, "run": i, "success": int(ok),
                     "time_s": 50.0 + i % 7, "rud_tv_deg": 100.0 + i % 5}
                )  # fmt: skip
    return rows


def test_claims_are_decided_by_paired_tests():
    ep = Episodes(_rows({"hdao": 1.0, "ppo": 0.7, "hdao-dcpa": 0.98}))
    assert claim_hdao_always_avoids(ep).holds is True
    assert _beats("ppo")(ep).holds is True  # 54 discordant pairs, all for HDAO
    assert _beats("hdao-dcpa")(ep).holds is False  # 3 discordant pairs: not significant
    assert _beats("hdao-co")(ep).holds is None  # not run
    worse = Episodes(_rows({"hdao": 0.8, "ppo": 0.9}))
    assert claim_hdao_always_avoids(worse).holds is False
    assert _beats("ppo")(worse).holds is False


def test_expect_says_whether_episodes_were_reproduced(tmp_path):
    s = CompareSettings(["static"], ["apf"], runs=2, out=tmp_path / "a", workers=1, progress=False)
    run_compare(s, log=lambda m: None)
    got, ref = tmp_path / "a" / "episodes.csv", tmp_path / "ref.csv"
    shutil.copy(got, ref)
    rep = compare_episode_files(got, ref)
    assert rep.identical and "byte for byte" in rep.text
    lines = ref.read_text().splitlines(keepends=True)
    head = lines[0].strip().split(",")
    row = lines[1].rstrip("\n").split(",")
    i = head.index("rud_tv_deg")
    row[i] = repr(float(row[i]) * (1 + 1e-12))  # a last-bits difference, re-signed
    row[-1] = row_checksum(row[:-1])
    ref.write_text("".join([lines[0], ",".join(row) + "\n", *lines[2:]]))
    rep = compare_episode_files(got, ref)
    assert not rep.identical
    assert "1 of 2 common episodes differ in metrics only, 0 in outcome" in rep.text, rep.text
    assert "largest relative difference 1e-12 (rud_tv_deg of apf static 0)" in rep.text, rep.text
    assert "tables identical at printed precision: yes" in rep.text
    lines[2] = lines[2].replace(",success,,1,", ",timeout,,0,", 1)
    ref.write_text("".join(lines))
    rep = compare_episode_files(got, ref)
    assert "0 of 2 common episodes differ in metrics only, 1 in outcome" in rep.text, rep.text
    assert "tables identical at printed precision: no" in rep.text
    assert "does not exist" in compare_episode_files(ref, tmp_path / "missing.csv").text


def test_expect_strict_exits_1_on_a_mismatch(tmp_path, capsys):
    from auvctl.cli import main

    args = ["compare", "--workers", "1", "--methods", "apf", "--scenarios", "static", "--runs", "1",
            "--no-progress", "--out", str(tmp_path / "a")]  # fmt: skip
    ref = tmp_path / "ref.csv"
    # a missing reference is a mistake, said before any episode runs
    assert_user_error([*args, "--expect", str(ref)], tmp_path, match="no such file")
    assert main(args) == 0
    shutil.copy(tmp_path / "a" / "episodes.csv", ref)
    assert main([*args, "--expect", str(ref), "--strict"]) == 0
    out = capsys.readouterr().out
    assert "byte for byte" in out and "platform: " in out and "simulator build" in out
    ref.write_text(ref.read_text().replace(",success,,1,", ",timeout,,0,", 1))
    assert main([*args, "--expect", str(ref)]) == 0
    assert main([*args, "--expect", str(ref), "--strict"]) == 1
    assert_user_error([*args, "--strict"], tmp_path, match="--strict needs --expect")


def test_held_out_condition_changes_the_worlds(tmp_path):
    import json

    from auvctl.cli import main

    out = tmp_path / "h"
    args = ["compare", "--workers", "1", "--methods", "apf", "--scenarios", "static", "--runs", "1"]
    assert main([*args, "--condition", "more-obstacles", "--seed", "9001", "--out", str(out),
                 "--no-progress"]) == 0  # fmt: skip
    meta = json.loads((out / "run.json").read_text())
    assert meta["condition"] == "more-obstacles"
    assert meta["scenarios"]["static"]["obstacles"]["count"] == [10, 12]
    assert_user_error([*args, "--condition", "storm", "--out", str(tmp_path / "x")], tmp_path,
                      match="--condition: unknown condition storm")  # fmt: skip


def test_a_metric_claim_takes_its_direction_from_the_test_statistic():
    """Wilcoxon's direction is the Hodges-Lehmann shift, not the mean: HDAO faster in most
    pairs but slower on average (one long outlier) counts as HDAO faster."""
    from auvctl.evaluation.reproduction import _smaller_metric

    rows = []
    for i in range(40):
        t_hdao = 50.0 + (200.0 if i == 0 else 0.0)  # one very slow run
        for m, t in (("hdao", t_hdao), ("rmpc", 51.0 + 0.01 * i)):
            rows.append({"method": m, "scenario": "static", "run": i, "success": 1, "time_s": t})
    c = _smaller_metric(Episodes(rows), "hdao", "rmpc", "static", "time_s")
    assert c.ok and not c.against and "static vs RMPC: +1." in c.text, c.text


def test_claims_count_significant_comparisons_in_both_directions():
    from auvctl.evaluation.reproduction import claim_only_hdao_at_high_speed

    rows = []
    for i in range(100):
        for m, ok in (("hdao", i >= 9), ("rmpc", True), ("capf-td3", i % 2 == 0 or i >= 9)):
            rows.append({"method": m, "scenario": "high-speed", "run": i, "success": int(ok)})
    v = claim_only_hdao_at_high_speed(Episodes(rows))
    assert v.holds is False
    assert "0 of 2 comparisons significant in HDAO's favour, 1 significant against it" in (
        v.evidence
    ), v.evidence
