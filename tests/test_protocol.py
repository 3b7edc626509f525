"""The confirmatory protocol: its file, the sealed seed, the statistics and verdicts, and the
committed confirmatory results against today's inputs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from auvctl.evaluation import confirm_stats as cs
from auvctl.evaluation.blocks import MARKERS
from auvctl.evaluation.protocol import (
    PROTOCOL_FILE,
    condition_seed,
    load_protocol,
    sealed_inputs,
    sealed_seed,
)

ROOT = Path(__file__).resolve().parents[1]
CONFIRM = ROOT / "results" / "confirm"


def test_the_protocol_file_is_complete_and_names_every_claim_of_the_reproduction():
    p = load_protocol()
    assert p.alpha == 0.05 and p.power_target >= 0.8 and p.min_seeds >= 5
    ids = {h.id for h in p.hypotheses}
    assert {f"P{i}" for i in range(1, 9)} <= ids  # the paper's eight claims
    assert p.episodes >= 1000  # the power analysis' count (protocol_power.csv)
    assert all(m in p.seeded + p.fixed for h in p.hypotheses for m in (h.a, *h.b))


def test_the_episode_count_is_the_power_analysis_choice():
    power = PROTOCOL_FILE.with_name("protocol_power.csv")
    last = power.read_text().splitlines()[-1]
    assert last.startswith("# chosen:"), "run auvctl confirm --plan PILOT"
    assert int(last.split()[2]) == load_protocol().episodes


def test_a_bad_protocol_is_refused_with_the_hypothesis_named(tmp_path):
    bad = tmp_path / "p.toml"
    bad.write_text(PROTOCOL_FILE.read_text().replace('kind = "superiority"', 'kind = "better"', 1))
    with pytest.raises(ValueError, match="P2: kind 'better'"):
        load_protocol(bad)


def test_the_sealed_seed_is_derived_from_all_three_inputs_and_changes_with_each():
    base = sealed_seed("c", "w", "p")
    digest = __import__("hashlib").sha256(b"auvctl-confirm\nc\nw\np").hexdigest()
    assert base == 2**59 | int(digest[:15], 16)
    assert len({base, sealed_seed("c2", "w", "p"), sealed_seed("c", "w2", "p"),
                sealed_seed("c", "w", "p2")}) == 4  # fmt: skip
    assert condition_seed(base, "nominal") == base
    assert len({condition_seed(base, c) for c in load_protocol().conditions}) == 4


def test_the_weights_digest_covers_every_shipped_tensor(tmp_path):
    import shutil

    from auvctl.evaluation.protocol import shipped_tensor_files, weights_digest

    models = tmp_path / "models"
    shutil.copytree(ROOT / "models" / "ppo", models / "ppo")
    files = shipped_tensor_files(models)
    assert any("seeds/seed" in f.as_posix() for f in files)
    before = weights_digest(models)
    f = next(f for f in files if f.suffix == ".safetensors" and "seeds" in f.as_posix())
    f.write_bytes(f.read_bytes()[:-1] + bytes([f.read_bytes()[-1] ^ 1]))
    assert weights_digest(models) != before


# --------------------------------------------------------------------- statistics
def _scores(rates: list[float], n: int = 1000, seeded: bool = True) -> cs.Scores:
    rows = []
    for k, p in enumerate(rates):
        for s in ("static", "low-speed", "high-speed"):
            x = round(p * n)
            rows += [{"method": f"m{k}", "scenario": s, "run": i, "success": int(i < x),
                      "rud_tv_deg": 100.0 + i % 7, "time_s": 40.0} for i in range(n)]  # fmt: skip
    return cs.scores(rows, [f"m{k}" for k in range(len(rates))],
                     ("static", "low-speed", "high-speed"), "success", seeded)  # fmt: skip


def test_a_method_without_seeds_keeps_its_episode_uncertainty():
    fixed = _scores([0.99], seeded=False)
    learned = _scores([0.99, 0.99, 0.99, 0.99, 0.99])
    r = cs.compare(learned, fixed, None, "superiority", "success", 0.01, 0.05)
    assert r["se"] > 0 and r["ci"][1] - r["ci"][0] > 0
    perfect = _scores([1.0], seeded=False)  # 100 %: Agresti-Coull keeps a spread
    r = cs.compare(_scores([1.0] * 5), perfect, None, "superiority", "success", 0.01, 0.05)
    assert r["ci"][1] > r["ci"][0]


def test_a_zero_width_comparison_is_an_error_not_a_verdict():
    z = cs.Scores(np.ones(5), np.ones((5, 3)), np.zeros(5), np.zeros((5, 3)), 100, True)
    with pytest.raises(ValueError, match="zero"):
        cs.compare(z, z, None, "superiority", "success", 0.01, 0.05)


def test_three_valued_verdicts():
    p = load_protocol()
    a_good = _scores([0.99, 0.985, 0.99, 0.995, 0.99])
    b_bad = _scores([0.90, 0.91, 0.92, 0.90, 0.91])
    same = _scores([0.95, 0.951, 0.949, 0.95, 0.95], n=3000)
    comps = []
    for name, a, b in (("sup", a_good, b_bad), ("ref", b_bad, a_good), ("eq", same, same)):
        r = cs.compare(a, b, None, "superiority", "success", 0.01, p.alpha)
        comps.append(cs.Comparison(name, "f", "superiority", "success", "a", "b", "nominal",
                                   margin=0.01, seeds_a=5, seeds_b=5, **r))  # fmt: skip
    words = {c.hypothesis: c.verdict for c in cs.adjust(comps, p.alpha)}
    assert words["sup"] == "supported" and words["ref"] == "refuted"
    assert words["eq"] == "refuted"  # equivalence shown where superiority was claimed
    noisy = _scores([0.99, 0.90, 0.97, 0.93, 0.99], n=100)
    r = cs.compare(noisy, _scores([0.95] * 5, n=100), None, "superiority", "success", 0.01, 0.05)
    c = cs.adjust([cs.Comparison("x", "f", "superiority", "success", "a", "b", "nominal",
                                 margin=0.01, seeds_a=5, seeds_b=5, **r)], 0.05)[0]  # fmt: skip
    assert c.verdict == "inconclusive"
    assert "seeds" in cs.what_decides(noisy, _scores([0.95] * 5, n=100), c.delta, 0.01, 0.05, 0.8)
    assert cs.claim_verdict(["supported", "inconclusive"]) == "inconclusive"
    assert cs.claim_verdict(["supported", "refuted"]) == "refuted"


def _seeds_needed(text: str) -> int:
    return int(text.split(" training seeds")[0].split()[-1])


def test_what_decides_measures_from_the_null_boundary_at_the_holm_level():
    """An at-least claim 1.9 points below 100 % with a 1-point margin is 0.9 points from its
    boundary, not 1.9; and Holm's correction over a family asks for more seeds."""
    a = _scores([0.972, 0.99, 0.975, 0.988, 0.98])
    delta = float(np.mean(a.pooled)) - 1.0
    assert delta == pytest.approx(-0.019)
    by_estimate = cs.what_decides(a, None, delta, 0.01, 0.05, 0.8)  # as if superiority
    at_least = cs.what_decides(a, None, delta, 0.01, 0.05, 0.8, kind="at-least")
    assert "as here" in by_estimate and "as here" not in at_least
    family = cs.what_decides(a, None, delta, 0.01, 0.05, 0.8, kind="at-least", family_size=7)
    assert _seeds_needed(family) > _seeds_needed(at_least) > 5
    # a superiority claim against its estimate is refuted two-sided: half the level
    against = cs.what_decides(a, None, -0.009, 0.01, 0.05, 0.8, family_size=7)
    toward = cs.what_decides(a, None, 0.009, 0.01, 0.05, 0.8, family_size=7)
    assert _seeds_needed(against) > _seeds_needed(toward)
    # the plan's projections name a design, never "as here"
    plan = cs.what_decides(a, None, delta, 0.01, 0.05, 0.8, as_here=False)
    assert plan == "5 training seeds per learned method at 1000 episodes per scenario"


def test_holm_is_statsmodels_and_adjusts_within_a_family_only():
    comps = [cs.Comparison(f"h{i}", fam, "superiority", "success", "a", "b", "nominal",
                           delta=0.0, se=1.0, df=10.0, ci=(0.0, 0.0), margin=0.01,
                           p_support=p, p_refute=0.5, power=0.5, seeds_a=5, seeds_b=5)
             for i, (fam, p) in enumerate([("x", 0.03), ("x", 0.01), ("y", 0.03)])]  # fmt: skip
    adj = cs.adjust(comps, 0.05)
    assert [round(c.p_support_adj, 3) for c in adj] == [0.03, 0.02, 0.03]
    assert [c.verdict for c in adj] == ["supported", "supported", "supported"]


def test_paired_secondary_tests():
    d = np.array([1.0] * 30 + [0.0] * 970)
    mean, sup, ref = cs.paired_test(d, "superiority", 0.01)
    assert mean == pytest.approx(0.03) and sup < 0.001 and ref > 0.5
    assert cs.paired_test(np.zeros(100), "superiority", 0.01)[2] == 0.0  # equivalent
    mean, sup, ref = cs.paired_test(np.zeros(100), "noninferiority", 0.01)
    assert sup == 0.0 and ref == 1.0


def test_power_grows_with_the_smallest_effect_and_shrinks_with_spread():
    assert cs.power_at(1.0, 0.2, 50, 0.05) > 0.99
    assert cs.power_at(0.1, 1.0, 50, 0.05) < 0.1
    assert math.isnan(cs.power_at(1.0, 0.0, 50, 0.05))


# -------------------------------------------------------- the committed results
@pytest.mark.skipif(not (CONFIRM / "confirm.json").exists(), reason="no confirmatory run yet")
def test_the_committed_confirmatory_results_were_made_from_todays_inputs():
    """The sealed seed, the protocol, the code and the weights must be those the committed
    results were made from: a change to any of them calls for `make confirm` again."""
    made = json.loads((CONFIRM / "confirm.json").read_text())
    now = sealed_inputs(ROOT / "models")
    for key in ("code_fingerprint", "weights_digest", "protocol_digest", "seed"):
        assert made[key] == now[key], f"{key} changed since results/confirm: run make confirm"
    hist = [json.loads(ln) for ln in (CONFIRM / "history.jsonl").read_text().splitlines()]
    assert hist and hist[-1]["seed"] == made["seed"]


DRAFT = """
version = 1
alpha = 0.05
correction = "holm"
power_target = 0.8
[episodes]
nominal = 3
heldout = 2
[margins]
success = 0.01
rud_tv_deg = 10.0
time_s = 2.0
[methods]
seeded = ["ppo"]
fixed = ["apf"]
heldout = ["ppo"]
conditions = ["nominal", "strong-current"]
min_seeds = 5
[[hypothesis]]
id = "T1"
claim = "ppo avoids more than apf"
where = "test"
family = "f"
kind = "superiority"
metric = "success"
a = "ppo"
b = ["apf"]
[[hypothesis]]
id = "T2"
claim = "ppo avoids in every condition"
where = "test"
family = "g"
kind = "at-least"
metric = "success"
a = "ppo"
value = 1.0
conditions = ["nominal", "strong-current"]
"""


@pytest.mark.slow
def test_confirm_runs_a_protocol_end_to_end_resumes_and_records_every_run(tmp_path, capsys):
    from auvctl.cli import main

    draft = tmp_path / "draft.toml"
    draft.write_text(DRAFT)
    out = tmp_path / "confirm"
    readme = tmp_path / "README.md"
    readme.write_text("".join(f"{MARKERS[b][0]}\n{MARKERS[b][1]}\n"
                              for b in ("confirm-headline", "confirm")))  # fmt: skip
    args = ["confirm", "--protocol", str(draft), "--out", str(out), "--workers", "1",
            "--no-progress", "--readme", str(readme)]  # fmt: skip
    assert main(args) == 0
    assert "| T1 |" in readme.read_text() and "verdicts.md" in readme.read_text()
    assert "| ppo | 5 |" in readme.read_text()  # the headline table, every seed's policy
    meta = json.loads((out / "confirm.json").read_text())
    assert meta["seed"] == sealed_inputs(ROOT / "models", draft)["seed"]
    nominal = json.loads((out / "nominal" / "run.json").read_text())
    assert nominal["base_seed"] == meta["seed"] >= 2**59
    held = json.loads((out / "heldout" / "strong-current" / "run.json").read_text())
    assert held["base_seed"] == condition_seed(meta["seed"], "strong-current")
    rows = (out / "verdicts.csv").read_text().splitlines()
    assert len(rows) == 1 + 1 + 2  # T1, and T2 in two conditions
    md = (out / "verdicts.md").read_text()
    assert "| T1 |" in md and "Holm" in md and "Every run of the protocol" in md
    assert meta["episode_cpu_s"] > 0 and "CPU-hours" in md and meta["platform"] in md
    assert main(args) == 0  # a second look: resumes (nothing to run) and is recorded
    hist = [json.loads(ln) for ln in (out / "history.jsonl").read_text().splitlines()]
    assert [bool(h.get("started")) for h in hist] == [True, False, True, False]
    assert hist[0]["resumed_episodes"] == 0 and hist[2]["resumed_episodes"] > 0
    assert hist[3]["verdicts"].keys() == {"T1", "T2"}


def test_confirm_checks_its_readme_before_any_sealed_episode(tmp_path, capsys):
    from auvctl.cli import main

    readme = tmp_path / "README.md"
    readme.write_text("no markers here\n")
    out = tmp_path / "o"
    assert main(["confirm", "--out", str(out), "--readme", str(readme)]) == 2
    err = capsys.readouterr().err
    assert "--readme" in err and "markers" in err and "Traceback" not in err
    assert not out.exists()  # nothing ran, nothing recorded


def test_confirm_refuses_a_bad_protocol_in_one_line(tmp_path, capsys):
    from auvctl.cli import main

    draft = tmp_path / "bad.toml"
    draft.write_text(
        DRAFT.replace('metric = "success"\na = "ppo"\nb', 'metric = "speed"\na = "ppo"\nb')
    )
    assert main(["confirm", "--protocol", str(draft), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "T1: metric 'speed'" in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()


def test_a_run_is_in_the_history_before_its_first_sealed_episode(tmp_path):
    """A killed run (Ctrl-C, a closed shell) must still show: the start is written first."""
    from auvctl.evaluation.confirm_report import history, history_markdown, record_start

    meta = {"out": tmp_path, "date": "2026-01-01T00:00:00Z", "seed": 2**59 + 1,
            "code_fingerprint": "c", "weights_digest": "w" * 64, "protocol_digest": "p",
            "episodes": 3}  # fmt: skip
    record_start(meta, 7)
    (line,) = history(tmp_path)
    assert line["started"] and line["resumed_episodes"] == 7 and line["verdicts"] == {}
    assert "started (resuming 7 sealed episodes)" in history_markdown(tmp_path)


def test_a_run_says_why_it_was_made_and_the_reason_is_one_line(tmp_path, capsys):
    from auvctl.cli import main
    from auvctl.evaluation.confirm_report import history, history_markdown, record_start

    meta = {"out": tmp_path, "date": "2026-01-01T00:00:00Z", "seed": 2**59 + 1,
            "code_fingerprint": "c", "weights_digest": "w" * 64, "protocol_digest": "p",
            "episodes": 3, "why": "re-render the advice"}  # fmt: skip
    record_start(meta, 7)
    assert history(tmp_path)[0]["why"] == "re-render the advice"
    assert "(why: re-render the advice)" in history_markdown(tmp_path)
    out = tmp_path / "o"
    for bad in (["--why", "a | b"], ["--why", "a `b`"], ["--why", "x", "--plan", "p"]):
        assert main(["confirm", "--out", str(out), *bad]) == 2
        err = capsys.readouterr().err
        assert "--why" in err and "Traceback" not in err and not out.exists()


def test_the_paper_claims_are_the_reproductions_in_the_same_order():
    """The README's exploratory column pairs P1-P8 with the reproduction's claims by order."""
    from auvctl.evaluation.reproduction import CLAIMS

    paper = [h for h in load_protocol().hypotheses if h.id.startswith("P")]
    assert [h.id for h in paper] == [f"P{i}" for i in range(1, len(CLAIMS) + 1)]
    for h, (claim, *_) in zip(paper, CLAIMS, strict=True):
        assert h.claim.split()[:2] == claim.split()[:2], (h.id, claim)


def test_the_readme_block_shows_the_exploratory_verdict_beside_the_confirmatory(tmp_path):
    from auvctl.evaluation.confirm_report import exploratory_verdicts

    before = exploratory_verdicts(ROOT / "results")
    assert sorted(before) == [f"P{i}" for i in range(1, 9)]
    assert set(before.values()) <= {
        "supported",
        "refuted",
        "inconclusive",
        "not tested",
        "supported per episode; not decided across seeds",
    }
    assert exploratory_verdicts(tmp_path) == {}  # no results folder: no column
    readme = (ROOT / "README.md").read_text()
    for pid, word in before.items():  # the README's column is this function's
        (row,) = [ln for ln in readme.splitlines() if ln.startswith(f"| {pid} |")]
        last = row.rstrip(" |").rsplit("| ", 1)[1]
        assert last == word or last.startswith(f"{word} (was "), row


def test_an_at_least_claim_reads_against_its_target_value():
    """The evidence of an at-least claim names its target (100 %), not a bare number."""
    from auvctl.evaluation.confirm_report import _vs

    assert _vs("1", "success") == "100 %" and _vs("0.99", "success", "cmems-scs") == (
        "99 % (cmems-scs)"
    )
    assert _vs("rmpc", "success") == "rmpc" and _vs("60", "time_s") == "60 s"


def _decided_run(out: Path, seed: int) -> None:
    """A decided confirm run of ``seed`` in ``out``, as an older auvctl left it."""
    (out / "nominal").mkdir(parents=True)
    (out / "nominal" / "run.json").write_text(json.dumps({"base_seed": seed}))
    meta = {"seed": seed, "date": "2026-12-21T00:00:00Z", "code_fingerprint": "c0",
            "weights_digest": "w" * 64, "methods": {}, "episodes": 1,
            "headline": [{"method": "ppo", "scenario": "static", "policies": 5,
                          "avoid_pct": 97.0, "avoid_min": 96.0, "avoid_max": 98.0,
                          "rud_deg": 110.0}]}  # fmt: skip
    (out / "confirm.json").write_text(json.dumps(meta))
    (out / "verdicts.md").write_text("old verdicts\n")
    line = {"seed": seed, "verdicts": {"T1": "refuted", "T2": "inconclusive"}}
    (out / "history.jsonl").write_text(json.dumps(line) + "\n")


def test_new_sealed_inputs_move_the_decided_run_aside_and_the_readme_shows_both(tmp_path):
    """A change of weights (a new seed) moves the old run to before/SEED, whole, the history
    stays, and the README blocks give every moved figure and verdict with both values."""
    from auvctl.errors import UserError
    from auvctl.evaluation.confirm_archive import folder_seed, move_aside, previous_run
    from auvctl.evaluation.confirm_report import (
        headline_markdown,
        readme_markdown,
        verdict_summary,
    )

    out = tmp_path / "confirm"
    _decided_run(out, 5)
    assert move_aside(out, 5, print) is None and folder_seed(out) == 5  # same seed: resumes
    dest = move_aside(out, 6, print)
    assert dest == out / "before" / "5" and (dest / "nominal" / "run.json").is_file()
    assert folder_seed(out) is None and (out / "history.jsonl").is_file()
    assert (dest / "verdicts.md").read_text() == "old verdicts\n"
    prev = previous_run(out)
    assert prev["seed"] == 5 and prev["verdicts"] == {"T1": "refuted", "T2": "inconclusive"}
    now = [{**prev["headline"][0], "avoid_pct": 99.0}]
    row = headline_markdown(now, prev["headline"]).splitlines()[2]
    assert "99.0 (was 97.0) [96.0, 98.0]" in row and "| 110 |" in row  # rudder did not move
    (tmp_path / "draft.toml").write_text(DRAFT)
    p = load_protocol(tmp_path / "draft.toml")
    one = {"family": "f", "kind": "superiority", "metric": "success", "a": "ppo", "b": "apf",
           "condition": "nominal", "delta": 0.01, "se": 0.01, "df": 4.0, "ci": (0.0, 0.02),
           "margin": 0.0, "p_support": 0.01, "p_refute": 0.9, "power": 0.9, "seeds_a": 5,
           "seeds_b": 1}  # fmt: skip
    comps = [cs.Comparison(hypothesis=h, verdict=v, **one)
             for h, v in (("T1", "supported"), ("T2", "inconclusive"))]  # fmt: skip
    meta = {"date": "2026-12-22T00:00:00Z", "seed": 6, "episodes": 3, "heldout_episodes": 2,
            "code_fingerprint": "c1", "weights_digest": "v" * 64, "exploratory": {}}  # fmt: skip
    block = readme_markdown(p, comps, meta, out, prev)
    assert "**supported** (was **refuted**)" in block and "| **inconclusive** |" in block
    assert "before/5/confirm.json" in block
    summary = verdict_summary(p, comps)
    assert "**supported**: ppo avoids more than apf (T1)" in summary
    assert "- **inconclusive**: T2" in summary
    _decided_run(tmp_path / "again", 5)
    (tmp_path / "again" / "before" / "5").mkdir(parents=True)  # a clash is refused
    with pytest.raises(UserError, match="exists already"):
        move_aside(tmp_path / "again", 6, print)


def test_an_interrupted_move_is_finished_and_moved_episodes_are_not_this_runs(tmp_path):
    """A move killed half-way (its seed files still in place, or all moved but the folder
    not yet renamed) is finished by the next run; the new run counts none of the moved
    episodes as its own."""
    from auvctl.evaluation.confirm import _played, episode_hours
    from auvctl.evaluation.confirm_archive import folder_seed, move_aside, pending_move

    out = tmp_path / "confirm"
    _decided_run(out, 5)
    (out / "nominal" / "episodes.csv").write_text("method\nppo\nppo\n")
    (out / "nominal" / "timing.csv").write_text("episode_wall_s\n3600\n")
    assert _played(out) == 2 and episode_hours(out) == 1.0
    part = out / "before" / ".5.partial"
    part.mkdir(parents=True)
    (out / "verdicts.md").rename(part / "verdicts.md")  # killed after the first file
    assert folder_seed(out) == 5 and pending_move(out) == 5
    assert move_aside(out, 6, print) == out / "before" / "5" and not part.exists()
    assert (out / "before" / "5" / "verdicts.md").is_file() and _played(out) == 0
    assert episode_hours(out) == 0.0
    _decided_run(tmp_path / "b", 5)
    part = tmp_path / "b" / "before" / ".5.partial"
    part.mkdir(parents=True)
    for name in ("nominal", "confirm.json", "verdicts.md"):  # killed before the rename
        (tmp_path / "b" / name).rename(part / name)
    assert folder_seed(tmp_path / "b") is None and pending_move(tmp_path / "b") == 5
    assert move_aside(tmp_path / "b", 6, print) == tmp_path / "b" / "before" / "5"


def test_a_moved_runs_summaries_are_committed_and_its_episodes_are_not():
    import shutil
    import subprocess

    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")

    def ignored(rel: str) -> bool:
        args = ["git", "-C", str(ROOT), "check-ignore", "-q", "--no-index", rel]
        return subprocess.run(args, check=False).returncode == 0

    moved = "results/confirm/before/5"
    assert ignored(f"{moved}/nominal/episodes.csv") and ignored(f"{moved}/heldout")
    assert ignored(f"{moved}/nominal") and ignored("results/confirm/before/.5.partial/x")
    for name in ("confirm.json", "verdicts.md", "verdicts.csv", "headline.md"):
        assert not ignored(f"{moved}/{name}"), name


def test_a_run_on_new_sealed_inputs_needs_new_run_and_moves_nothing_without_it(tmp_path):
    """A decided run of other inputs is never moved aside (nor new sealed episodes played)
    unless asked: a script or a habit that runs make confirm after retraining gets one
    line naming what changed."""
    from conftest import assert_user_error_here

    from auvctl.errors import UserError
    from auvctl.evaluation.confirm import _move_aside

    out = tmp_path / "confirm"
    _decided_run(out, 5)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    said = "changed since, which seals new episodes: rerun with --new-run"
    assert_user_error_here(["confirm", "--out", str(out), "--workers", "1"], tmp_path, said)
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before
    inputs = {"seed": 6, "weights_digest": "w" * 64, "code_fingerprint": "c0",
              "protocol_digest": "p1"}  # fmt: skip
    with pytest.raises(UserError, match="the protocol changed since"):
        _move_aside(out, inputs, True, False)
    assert _move_aside(out, inputs, True, True) == "before/5" and folder_seed_is_none(out)


def folder_seed_is_none(out: Path) -> bool:
    from auvctl.evaluation.confirm_archive import folder_seed

    return folder_seed(out) is None


def test_odd_confirm_folders_are_one_line_and_nothing_moves(tmp_path):
    """Links among a run's files, a staging folder or before/ that is a file, a seed that
    is no integer, a confirm.json that is no run's, a moved run the README cannot read:
    each is refused before anything is written or moved."""
    from auvctl.errors import UserError
    from auvctl.evaluation.confirm_archive import move_aside, previous_run

    def case(name: str, spoil, said: str, call=lambda out: move_aside(out, 6, print)) -> None:
        out = tmp_path / name
        _decided_run(out, 5)
        spoil(out)
        files = {p: (p.read_bytes() if p.is_file() else None) for p in sorted(out.rglob("*"))}
        with pytest.raises(UserError, match=said):
            call(out)
        assert files == {p: (p.read_bytes() if p.is_file() else None)
                         for p in sorted(out.rglob("*"))}, name  # fmt: skip

    def link_nominal(out: Path) -> None:
        (out / "nominal").rename(out / "elsewhere")
        (out / "nominal").symlink_to("elsewhere")

    def write(rel: str, text: str):
        def spoil(out: Path) -> None:
            (out / rel).parent.mkdir(parents=True, exist_ok=True)
            (out / rel).write_text(text)

        return spoil

    case("link", link_nominal, "is a link")
    case("partial", write("before/.5.partial", "x"), "is not a folder")
    case("before", write("before", "x"), "is not a folder")
    case("seed", write("nominal/run.json", '{"base_seed": 5.9}'), "no integer 'base_seed'")
    case("list", write("confirm.json", "[1]"), "not a decided run's")
    good = json.dumps({"seed": 4, "date": 7, "code_fingerprint": "c", "weights_digest": "w"})
    case("prev", write("before/4/confirm.json", good), "date, seed", previous_run)
    nan = {"seed": 4, "date": "d", "code_fingerprint": "c", "weights_digest": "w",
           "headline": [{"method": "m", "scenario": "s", "avoid_pct": "NaN"}]}  # fmt: skip
    case("nan", write("before/4/confirm.json", json.dumps(nan)), "headline", previous_run)
