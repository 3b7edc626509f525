"""A griffe extension for the documentation site (mkdocs.yml): auvctl's subpackages that
live outside ``src/auvctl`` (``baselines/``, ``hdao/``, ``evaluation/``, mapped by
``[tool.setuptools] package-dir`` in pyproject.toml) loaded as ``auvctl.baselines``,
``auvctl.hdao`` and ``auvctl.evaluation``, so the API reference can document them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import griffe

ROOT = Path(__file__).resolve().parents[1]
#: subpackage name -> its folder (as pyproject.toml maps them)
SUBPACKAGES = {
    "baselines": ROOT / "baselines",
    "hdao": ROOT / "hdao",
    "evaluation": ROOT / "evaluation",
}


class OutsideSubpackages(griffe.Extension):
    """Attach the folders of :data:`SUBPACKAGES` to the ``auvctl`` package griffe loads."""

    def on_package(self, *, pkg: griffe.Module, loader: griffe.GriffeLoader, **kwargs: Any) -> None:
        if pkg.name != "auvctl":
            return
        for name, folder in SUBPACKAGES.items():
            if name in pkg.members or not folder.is_dir():
                continue
            sub = loader.load(folder, submodules=True)
            if isinstance(sub, griffe.Module):
                pkg.set_member(name, sub)
