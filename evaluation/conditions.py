"""Held-out conditions for ``auvctl compare --condition NAME``: worlds no method was
trained or tuned on (docs/evaluation.md, "Held-out evaluation").

Each condition is a set of scenario overrides applied to every scenario; run them on a
base seed that was never used before (``make heldout`` uses ``HELDOUT_SEED``) so the
episodes themselves are new too.  Training used only the ``train`` and ``train-eval``
seed namespaces, never ``compare``'s (auvctl.seeds).
"""

from __future__ import annotations

from typing import Any

from auvctl.world.currents import CurrentSpec, SyntheticCurrentConfig

#: base seed of the held-out runs (``make heldout``); the paper's tables use 2026
HELDOUT_SEED = 9001

CONDITIONS: dict[str, tuple[str, dict[str, Any]]] = {
    "nominal": ("the scenarios as defined", {}),
    "strong-current": (
        "synthetic current with every speed range doubled (drift 0.1-0.5 m/s, vortex "
        "0.1-0.4 m/s, tide up to 0.16 m/s, turbulence sigma x2)",
        {
            "current": CurrentSpec(
                "synthetic",
                {
                    "config": SyntheticCurrentConfig(
                        drift_speed=(0.1, 0.5),
                        vortex_speed=(0.1, 0.4),
                        tide_amplitude=(0.0, 0.16),
                        gm_sigma=(0.06, 0.06, 0.01),
                    )
                },
            )
        },
    ),
    "more-obstacles": (
        "10-12 obstacles instead of 6-8 (same sizes, speeds and placement rules)",
        {"obstacles": {"count": (10, 12)}, "k_max": 12},
    ),
    "cmems-scs": (
        "the real CMEMS South China Sea current sample instead of the synthetic field",
        {"current": CurrentSpec("cmems-scs")},
    ),
}


def condition_overrides(name: str) -> dict[str, Any]:
    """The scenario overrides of condition ``name`` (KeyError if unknown)."""
    return dict(CONDITIONS[name][1])
