"""Imports point one way: the core knows nothing of baselines/, hdao/ or evaluation/."""

import ast
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "src" / "auvctl"
FORBIDDEN = ("auvctl.baselines", "auvctl.hdao", "auvctl.evaluation")


def _imports(path: Path) -> set[str]:
    mods = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            mods.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods.add(node.module)
    return mods


def test_core_does_not_import_controllers_or_harness():
    bad = []
    for path in CORE.rglob("*.py"):
        for mod in _imports(path):
            if mod.startswith(FORBIDDEN):
                bad.append(f"{path.relative_to(CORE)} imports {mod}")
    assert not bad, bad


def test_cli_finds_commands_by_name_only():
    # the CLI reaches the harness through "module:function" strings, imported lazily
    assert not any(m.startswith(FORBIDDEN) for m in _imports(CORE / "cli.py"))
