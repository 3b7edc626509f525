"""Every ```python block of README.md and docs/*.md runs as a user would copy it.

Blocks are collected from the pages, so a new one is covered with no extra step. A block
preceded by the line ``<!-- no-test -->`` is a fragment and is skipped. Each block runs in
a fresh namespace with a temporary folder as the working directory; a block importing an
optional dependency that is missing is skipped. :data:`SHORTER` shortens training runs
(the same code, fewer steps); :data:`SETUP` prepares files a page's shell lines make
first; :data:`CHECKS` asserts what a page claims of its code (parity and the like).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
OPT_OUT = "<!-- no-test -->"
#: optional dependencies (extras): a block importing one that is missing is skipped
OPTIONAL = ("onnxruntime", "onnx", "stable_baselines3", "torch", "plotly", "ray", "tianshou",
            "skrl", "tensorboard")  # fmt: skip
#: the same code with fewer steps (training lengths only)
SHORTER = {
    "num_envs=16": "num_envs=2",
    "seed=0))\nmodel.learn(200_000)": "seed=0), n_steps=64, batch_size=64, n_epochs=2)\n"
    "model.learn(256)",
}
FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```", re.S | re.M)


def blocks(page: Path) -> list[tuple[int, str]]:
    """(line number, code) of every python block of ``page`` not opted out."""
    text = page.read_text()
    out = []
    for m in FENCE.finditer(text):
        before = text[: m.start()].rstrip().splitlines()
        if before and before[-1].strip() == OPT_OUT:
            continue
        out.append((text.count("\n", 0, m.start()) + 1, m.group(1)))
    return out


SNIPPETS = [
    pytest.param(page, code, id=f"{page.name}:{line}")
    for page in PAGES
    for line, code in blocks(page)
]


def test_the_pages_have_snippets():
    names = {p.values[0].name for p in SNIPPETS}
    assert {"README.md", "onnx.md", "controllers.md", "environment.md"} <= names


def test_every_shortening_is_used():
    codes = [p.values[1] for p in SNIPPETS]
    assert all(any(old in c for c in codes) for old in SHORTER)


def _skip_missing(code: str) -> None:
    for mod in OPTIONAL:
        if re.search(rf"^\s*(import|from)\s+{mod}\b|,\s*{mod}\b", code, re.M):
            pytest.importorskip(mod)


def _export_hdao(tmp: Path) -> None:
    from auvctl.cli import main

    assert main(["export", "hdao", "--onnx", str(tmp / "hdao.onnx")]) == 0


#: page name -> what its shell lines make before its python runs
SETUP: dict[str, Callable[[Path], None]] = {"onnx.md": _export_hdao}


def _onnx_parity(ns: dict[str, Any]) -> None:
    """docs/onnx.md's decide() gives HDAOController's actions through whole episodes."""
    from auvctl.env import make_config
    from auvctl.env.episode import controller_config, controller_view
    from auvctl.env.gym_env import AUVAvoidEnv
    from auvctl.evaluation.registry import resolve

    worst = 0.0
    for scenario, seed in (("static", 3), ("high-speed", 7)):
        ctrl = resolve("hdao").make()
        env = AUVAvoidEnv(config=make_config(scenario, **ctrl.env_overrides))
        obs, info = env.reset(seed=seed)
        ctrl.reset(seed, {**controller_view(info), "config": controller_config(env.config)})
        ns.update(target=None, mode=0, k=0, need=True)
        for step in range(300):
            a = ctrl.act(obs, controller_view(info))
            if step % ns["repeat"] == 0:
                x = info["auv_state"]
                mine = ns["decide"](obs, x[:3], float(x[5]), info["goal"])
                worst = max(worst, float(np.abs(np.asarray(mine) - a).max()))
            obs, _, term, trunc, info = env.step(a)
            if term or trunc:
                break
    assert worst < 1e-5, worst
    assert ns["lead"] == 64.0


def _sb3_trained(ns: dict[str, Any]) -> None:
    model = ns["model"]
    assert model.num_timesteps >= 256
    buf = model.rollout_buffer
    for a in (buf.observations, buf.rewards, buf.values, buf.log_probs):
        assert np.isfinite(a).all()


def _gym_step(ns: dict[str, Any]) -> None:
    env = ns["env"]
    assert env.observation_space.contains(ns["obs"])
    assert all(v is not None for v in ns["info"].values())


#: (page name, a line of the block) -> what the page claims of that code
CHECKS: dict[tuple[str, str], Callable[[dict[str, Any]], None]] = {
    ("onnx.md", "def decide("): _onnx_parity,
    ("environment.md", "model.learn("): _sb3_trained,
    ("environment.md", "env.step(env.action_space.sample())"): _gym_step,
    ("README.md", "gym.make("): _gym_step,
}


@pytest.mark.parametrize(("page", "code"), SNIPPETS)
def test_snippet_runs(page: Path, code: str, tmp_path, monkeypatch):
    _skip_missing(code)
    monkeypatch.chdir(tmp_path)
    if page.name in SETUP:
        SETUP[page.name](tmp_path)
    for old, new in SHORTER.items():
        code = code.replace(old, new)
    ns: dict[str, Any] = {"__name__": "__snippet__"}
    exec(compile(code, f"{page.name} snippet", "exec"), ns)
    for (name, marker), check in CHECKS.items():
        if name == page.name and marker in code:
            check(ns)


def test_opt_out_marker_skips_a_block(tmp_path):
    page = tmp_path / "p.md"
    page.write_text("```python\na = 1\n```\n\n<!-- no-test -->\n```python\nb = 2\n```\n")
    assert [c for _, c in blocks(page)] == ["a = 1\n"]
