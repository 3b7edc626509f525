"""The README, the documentation site and the release: short, generated, strict, versioned."""

import csv
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from auvctl.evaluation.blocks import (
    MARKERS,
    bench_markdown,
    block,
    headline_markdown,
    update_blocks,
)

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
PAGES = [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
#: what a user's clone cannot resolve: tracker numbers, folders beside the clone, the
#: machine the project was built on
FORBIDDEN = re.compile(
    r"issue #?\d|#1\d\b|\.\./shared|this\s+machine|this\s+workplace|session \d|"
    r"machines?\s+this\s+project\s+runs\s+on",
    re.IGNORECASE,
)  # \s+: a phrase broken across lines counts too


def _summary() -> list[dict]:
    with (RESULTS / "summary.csv").open() as fh:
        return list(csv.DictReader(fh))


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 200, len(lines)
    first_screen = "\n".join(lines[:40])
    assert "make compare" in first_screen and "make test" in first_screen
    assert "results/episode_hdao_high_speed.gif" in first_screen


def test_the_readme_headline_is_the_confirmatory_table_on_its_first_screen():
    """The README's headline table is the one `make confirm` wrote beside its verdicts
    (every method x scenario on the sealed episodes), before any history or how-to."""
    text = (ROOT / "README.md").read_text()
    table = (RESULTS / "confirm" / "headline.md").read_text().split("\n\n", 1)[1]
    assert f"\n\n{table}" in block(text, "confirm-headline"), "run make confirm"
    assert text.index("<!-- confirm-headline:start") < text.index("## Compare your own")
    assert "<!-- headline:start" not in text  # the exploratory table lives in docs/results.md


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_no_page_points_outside_the_clone(page):
    hits = [m.group(0) for m in FORBIDDEN.finditer(page.read_text())]
    assert not hits, f"{page.name}: {hits[:5]}"


def test_the_headline_tables_are_generated_from_the_committed_results():
    meta = json.loads((RESULTS / "run.json").read_text())
    want = headline_markdown(_summary(), meta)
    fix = "auvctl report results --readme docs/results.md"
    page = ROOT / "docs" / "results.md"
    assert block(page.read_text(), "headline") == want, f"{page.name}: run `{fix}`"
    # every method x scenario, Avoid % and rudder
    rows = [r for r in want.splitlines() if r.startswith("| ") and not r.startswith("| method")]
    assert len(rows) == len({r["method"] for r in _summary()}) == len(meta["methods"])
    assert all(r.count("|") == 8 for r in rows)


def test_the_results_page_shows_the_committed_reproduction_and_bench_tables():
    text = (ROOT / "docs" / "results.md").read_text()
    generated = (RESULTS / "reproduction.md").read_text().split("\n\n", 1)[1]
    assert block(text, "reproduction") == generated
    bench = RESULTS / "bench.json"
    assert bench.exists(), "make bench"
    assert block(text, "bench") == bench_markdown(json.loads(bench.read_text()))


def test_the_safety_layer_table_is_every_learned_method_alone_and_under_it():
    """docs/results.md's shield block is what `auvctl report results --readme` writes from
    results/shield: one row per learned method, its figures alone and under the layer."""
    from auvctl.evaluation.blocks import shield_markdown
    from auvctl.evaluation.report import load_episodes

    shield = RESULTS / "shield"
    want = shield_markdown(load_episodes(shield), json.loads((shield / "run.json").read_text()))
    assert block((ROOT / "docs" / "results.md").read_text(), "shield") == want, "make results"
    rows = [r for r in want.splitlines() if r.startswith("| ") and "method" not in r]
    methods = json.loads((shield / "run.json").read_text())["methods"]
    assert len(rows) == len(methods) // 2 and all(r.count(" / ") == 10 for r in rows)
    fake = [{"method": m, "scenario": s, "success": ok, "rud_tv_deg": 100.0 + 10 * ok,
             "controller_stats": '{"shield_share": 0.05}' if "+" in m else ""}
            for m in ("x", "x+shield") for s in ("static", "low-speed", "high-speed")
            for ok in (m == "x+shield", True)]  # fmt: skip
    meta = {"methods": ["x", "x+shield"], "runs": 2}
    row = shield_markdown(fake, meta).splitlines()[-1]
    want_row = ["x", "50 / 50 / 50", "100 / 100 / 100", "110 / 110 / 110", "110 / 110 / 110",
                "5.0 / 5.0 / 5.0"]  # fmt: skip
    assert row == "| " + " | ".join(want_row) + " |"
    from auvctl.errors import UserError

    bad = [
        (fake[1:], "has 1 of 2 static episodes"),  # a row missing
        ([*fake, {**fake[0], "method": "y"}], "which run.json does not name"),
        ([r for r in fake if r["method"] == "x"], "has 0 of 2"),
        ([{**r, "controller_stats": "[1]"} for r in fake], "hold no share"),
    ]
    for rows, said in bad:
        with pytest.raises(UserError, match=said):
            shield_markdown(rows, meta)
    with pytest.raises(UserError, match="no method with and without"):
        shield_markdown(fake[:6], {"methods": ["x"], "runs": 2})


def test_update_blocks_replaces_only_what_is_marked():
    start, end = MARKERS["headline"]
    text = f"intro\n{start}\nold\n{end}\nrest\n"
    new, done = update_blocks(text, {"headline": "new\n", "bench": "b\n"})
    assert new == f"intro\n{start}\nnew\n{end}\nrest\n" and done == ["headline"]
    with pytest.raises(ValueError, match="markers"):
        update_blocks("no markers", {"headline": "x"})
    with pytest.raises(ValueError, match="never ends"):
        update_blocks(f"{start}\nno end", {"headline": "x"})


def test_a_long_run_keeps_edits_made_to_its_page_meanwhile(tmp_path, capsys):
    from auvctl.evaluation.blocks import read_targets, write_targets

    start, end = MARKERS["confirm"]
    page = tmp_path / "README.md"
    page.write_text(f"intro\n{start}\nold\n{end}\n")
    texts = read_targets([str(page)], ("confirm",))  # checked before the run's work
    page.write_text(f"intro, edited meanwhile\n{start}\nold\n{end}\n")
    write_targets(texts, {"confirm": "new\n"}, "confirm")
    assert page.read_text() == f"intro, edited meanwhile\n{start}\nnew\n{end}\n"


def test_headline_markdown_rounds_and_marks_missing_cells():
    summary = [
        {"method": "hdao", "scenario": "static", "avoid_pct": 99.0, "rud_tv_deg_mean": 105.6},
        {"method": "rmpc", "scenario": "static", "avoid_pct": 0.0, "rud_tv_deg_mean": "nan"},
    ]
    out = headline_markdown(summary, {"runs": 100, "base_seed": 2026, "git_commit": "abc"})
    assert "| HDAO | 99 | 106 |" in out and "| RMPC | 0 | - |" in out


def test_bench_files_keep_each_machine_apart(tmp_path):
    from auvctl.evaluation.benchfile import record

    path = tmp_path / "bench.json"
    a = {"cpu": "CPU A", "platform": "platform: CPU A (x86_64)", "results": {"sim": {
        "single_step_us": 2.0}}}  # fmt: skip
    b = {"cpu": "CPU B", "platform": "platform: CPU B (x86_64)", "results": {"sim": {
        "single_step_us": 3.0}}}  # fmt: skip
    record(path, a)
    record(path, b)
    data = record(path, {**a, "results": {"sim": {"single_step_us": 1.5}}})  # A again
    assert [m["cpu"] for m in data["machines"]] == ["CPU A", "CPU B"]
    table = bench_markdown(json.loads(path.read_text()))
    header = table.splitlines()[0]
    assert "CPU A" in header and "CPU B" in header
    row = next(r for r in table.splitlines() if r.startswith("| single-vehicle"))
    assert row.endswith("| 1.50 | 3.00 |")  # each figure under its own machine's name
    assert "| - | - |" in table  # what neither measured


def test_the_committed_bench_file_names_its_cpu_and_platform():
    data = json.loads((RESULTS / "bench.json").read_text())
    assert data["machines"]
    for m in data["machines"]:
        assert m["cpu"] and m["platform"].startswith(f"platform: {m['cpu']} (")
        assert set(m["results"]) >= {"sim", "env", "mpc"}


def test_one_version_and_a_changelog_entry_for_it():
    from importlib.metadata import version

    import auvctl

    pyproject = (ROOT / "pyproject.toml").read_text()
    project = pyproject.split("[project]", 1)[1].split("\n[", 1)[0]
    assert 'dynamic = ["version"]' in project and "\nversion =" not in project
    assert 'version = { attr = "auvctl._version.__version__" }' in pyproject
    assert version("auvctl") == auvctl.__version__
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{auvctl.__version__}]" in changelog
    assert re.fullmatch(r"\d{4}\.\d{2}\.\d{2}\n", (ROOT / "models" / "VERSION").read_text())


def test_auvctl_models_prints_the_weights_version(capsys):
    from auvctl.cli import main

    assert main(["models"]) == 0
    version = (ROOT / "models" / "VERSION").read_text().strip()
    assert capsys.readouterr().out.startswith(f"weights version {version} ")


def test_the_documentation_site_builds_strictly(tmp_path):
    """A broken link, a missing page or an API object that cannot be found fails."""
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    p = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert p.returncode == 0, p.stderr[-3000:]
    api = (tmp_path / "api" / "index.html").read_text()
    for name in ("AUVAvoidEnv", "Controller", "resolve", "run_compare"):
        assert name in api


PROSE_MARK = re.compile(r"<!-- prose figures of results (\w+) -->")


def test_figures_quoted_in_prose_are_of_the_committed_results():
    """A page whose prose quotes figures of results/ names the results they were read from
    (results/run.json's experiment hash); when results/ is made anew (new code or weights)
    the mark no longer matches, and the prose has to be read again against the new tables."""
    want = json.loads((RESULTS / "run.json").read_text())["experiment_hash"]
    marked = {p.name: PROSE_MARK.search(p.read_text()) for p in PAGES}
    marked = {k: m.group(1) for k, m in marked.items() if m}
    assert {"results.md", "robustness.md", "hdao.md"} <= set(marked)
    stale = sorted(k for k, v in marked.items() if v != want)
    assert not stale, f"{stale}: prose figures of other results than results/ ({want})"


def test_figures_quoted_about_the_tuning_are_of_the_committed_ledger():
    """docs/tuning.md quotes the studies (repeats, counts, best trials): its mark names the
    ledger they were read from, the first 16 hex digits of results/tuning/trials.csv's
    SHA-256, so a regenerated ledger with other trials calls for reading them again."""
    import hashlib

    want = hashlib.sha256((RESULTS / "tuning" / "trials.csv").read_bytes()).hexdigest()[:16]
    got = re.search(r"<!-- prose figures of tuning (\w+) -->", (ROOT / "docs" / "tuning.md")
                    .read_text())  # fmt: skip
    assert got and got.group(1) == want, "docs/tuning.md: read its figures from the new ledger"
