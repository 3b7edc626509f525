"""Saving figures reproducibly: PNG and PDF beside each other, no creation date in the PDF,
so regenerating a report from the same episodes gives the same files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

PDF_METADATA = {"CreationDate": None}


def save_figure(fig: Any, stem: str | Path, dpi: int = 150) -> None:
    """Write ``stem.png`` and ``stem.pdf`` (``stem`` without suffix)."""
    stem = Path(stem)
    fig.savefig(stem.with_name(stem.name + ".png"), dpi=dpi)
    fig.savefig(stem.with_name(stem.name + ".pdf"), dpi=dpi, metadata=PDF_METADATA)
