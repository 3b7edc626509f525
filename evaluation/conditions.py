"""Held-out conditions for ``auvctl compare --condition NAME``: worlds no method was
trained or tuned on (docs/evaluation.md, "Held-out evaluation").

Each condition is a set of scenario overrides applied to every scenario (several combine:
``--condition strong-current,more-obstacles``); run them on a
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
    "current-unknown": (
        "controllers are told nothing of the current (zeros in the observation and in "
        "info['current']); the vehicle still moves in it",
        {"current_knowledge": {"mode": "none"}},
    ),
    "current-estimated": (
        "controllers are told a DVL-like estimate of the current: the truth + a per-episode "
        "bias (sigma 0.05 / 0.05 / 0.01 m/s) + a Gauss-Markov error (sigma 0.03 / 0.03 / "
        "0.005 m/s, 20 s)",
        {"current_knowledge": {"mode": "estimate"}},
    ),
    "fin-stuck": (
        "one fin (rudder or stern plane, equally likely) freezes where it is at a time drawn "
        "uniformly in 5-30 s",
        {"faults": {"stuck_fin": True}},
    ),
    "fin-slow": (
        "the fins slew at a quarter of their 30 deg/s",
        {"faults": {"fin_rate_scale": 0.25}},
    ),
    "thrust-loss": (
        "the propeller delivers 40-70 % of the commanded thrust (uniform per episode)",
        {"faults": {"thrust_scale": (0.4, 0.7)}},
    ),
    "actuator-delay": (
        "every command reaches the actuators 0.3 s late",
        {"faults": {"delay": 0.3}},
    ),
    "model-mismatch": (
        "the simulated vehicle's added mass, drag, lift, fin effectiveness, mass and "
        "inertia each differ by up to 20 % from the nominal model (buoyancy and centre of "
        "gravity by up to 20 % of their offsets), drawn per episode; controllers keep the "
        "nominal model",
        {"mismatch": {"level": 0.2}},
    ),
    "sonar": (
        "controllers see the obstacles through a forward-looking sonar (120 x 30 deg, 40 m, "
        "2 Hz, 90 % detection, noisy range and bearing, false contacts) and a Kalman "
        "tracker, instead of the truth",
        {"sonar": {"mode": "sonar"}},
    ),
    "pursuers": (
        "half of the moving obstacles steer toward the vehicle (0.1 rad/s) once it is within 25 m",
        {"obstacles": {"pursuit_fraction": 0.5}},
    ),
    "narrow-passage": (
        "a gate of two static spheres (radius 5-7 m) across the path, 3 m apart at their "
        "surfaces, besides the usual obstacles",
        {"obstacles": {"gate_gap": 3.0}},
    ),
    "dense": (
        "14-16 obstacles instead of 6-8",
        {"obstacles": {"count": (14, 16)}},
    ),
    "hard": (
        "the hard tier: 10-12 obstacles, half of the moving ones pursuers, and the gate",
        {"obstacles": {"count": (10, 12), "pursuit_fraction": 0.5, "gate_gap": 3.0}},
    ),
}


def condition_overrides(name: str) -> dict[str, Any]:
    """The scenario overrides of condition ``name``: one name, or several joined by
    commas (``strong-current,more-obstacles``; see :func:`combine`)."""
    return combine(name)[1]


def combine(text: str) -> tuple[str, dict[str, Any]]:
    """Conditions named in ``text`` (comma-separated) -> (canonical name, overrides).

    The canonical name lists them in :data:`CONDITIONS` order without ``nominal``
    (``nominal`` alone when nothing is left), so the same combination always has one
    name.  Two conditions that set the same scenario value cannot be combined (ValueError
    naming both); nested settings (``obstacles``) merge key by key."""
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown or not names:
        raise ValueError(
            f"unknown condition {', '.join(unknown) or repr(text)}; "
            f"choose from {', '.join(CONDITIONS)} (several joined by commas)"
        )
    chosen = [n for n in CONDITIONS if n in names and n != "nominal"]
    merged: dict[str, Any] = {}
    owner: dict[str, str] = {}
    for n in chosen:
        for key, value in CONDITIONS[n][1].items():
            if isinstance(value, dict):
                sub = merged.setdefault(key, {})
                for k, v in value.items():
                    _claim(owner, f"{key}.{k}", n)
                    sub[k] = v
            else:
                _claim(owner, key, n)
                merged[key] = value
    return ",".join(chosen) or "nominal", merged


def _claim(owner: dict[str, str], key: str, name: str) -> None:
    if key in owner:
        raise ValueError(
            f"conditions {owner[key]} and {name} both set the scenario's {key}; "
            "combine conditions that change different things"
        )
    owner[key] = name
