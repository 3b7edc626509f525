"""REMUS 100 parameters: every physical constant of the vehicle model, with unit and source.

The default set is the nonlinear coefficient set of

    T. Prestero, "Verification of a six-degree of freedom simulation model for the
    REMUS autonomous underwater vehicle", M.Sc. thesis, MIT / WHOI, 2001,
    Appendix B (coefficient summary of Ch. 4, with the adjustments of Ch. 6 / App. C).

The body origin is the centre of buoyancy (CB).  Prestero's combined terms
(added-mass cross terms plus body and fin lift, e.g. ``Y_uv``, ``M_uq``) are used
as published; the *linearised* values of his Table D.2 (``X_u``, ``Z_w``, ``M_q``
about 1.54 m/s) are deliberately **not** part of the set: the HDAO paper's
Table 3 mixes them with the nonlinear ones, which counts damping and lift twice
(see docs/model.md).

Values that Prestero does not give (actuator limits, fin rate, thrust range) are
marked ``assumption`` and explained in their description.

Overrides go by the thesis symbol: ``remus100_parameters(B=299.0)``.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

PRESTERO = "Prestero (2001) App. B"


@dataclass(frozen=True)
class Param:
    """One named constant: value in SI units, unit string, source and description."""

    value: float
    unit: str
    source: str
    description: str


def _p(value: float, unit: str, description: str, source: str = PRESTERO) -> Param:
    return Param(float(value), unit, source, description)


_DEG = math.pi / 180.0

#: The default REMUS 100 set.  Keys are the thesis symbols (``|u|`` written ``abs``-free,
#: e.g. ``X_uu`` stands for X_{u|u|}).
REMUS100: Mapping[str, Param] = MappingProxyType(
    {
        # --- mass properties (Prestero Ch. 4, "Mass and inertia"; App. B) ---
        "W": _p(299.0, "N", "weight"),
        "B": _p(306.0, "N", "buoyancy (B > W: the vehicle is 7 N positively buoyant)"),
        "m": _p(30.48, "kg", "mass"),
        "x_G": _p(0.0, "m", "centre of gravity, x, body frame w.r.t. CB"),
        "y_G": _p(0.0, "m", "centre of gravity, y, body frame w.r.t. CB"),
        "z_G": _p(0.0196, "m", "centre of gravity, z (below CB), body frame w.r.t. CB"),
        "x_B": _p(0.0, "m", "centre of buoyancy, x (body origin)"),
        "y_B": _p(0.0, "m", "centre of buoyancy, y (body origin)"),
        "z_B": _p(0.0, "m", "centre of buoyancy, z (body origin)"),
        "I_xx": _p(0.177, "kg m^2", "moment of inertia about x_b"),
        "I_yy": _p(3.45, "kg m^2", "moment of inertia about y_b"),
        "I_zz": _p(3.45, "kg m^2", "moment of inertia about z_b"),
        # --- added mass (Prestero Ch. 4 "Added mass"; App. B) ---
        "X_udot": _p(-0.930, "kg", "surge added mass"),
        "Y_vdot": _p(-35.5, "kg", "sway added mass"),
        "Y_rdot": _p(1.93, "kg m/rad", "sway added mass due to yaw acceleration"),
        "Z_wdot": _p(-35.5, "kg", "heave added mass"),
        "Z_qdot": _p(-1.93, "kg m/rad", "heave added mass due to pitch acceleration"),
        "K_pdot": _p(-0.0704, "kg m^2/rad", "roll added inertia"),
        "M_wdot": _p(-1.93, "kg m", "pitch added mass due to heave acceleration"),
        "M_qdot": _p(-4.88, "kg m^2/rad", "pitch added inertia"),
        "N_vdot": _p(1.93, "kg m", "yaw added mass due to sway acceleration"),
        "N_rdot": _p(-4.88, "kg m^2/rad", "yaw added inertia"),
        # --- quadratic drag (Prestero Ch. 4 "Axial drag", "Crossflow drag", "Rolling drag") ---
        "X_uu": _p(-1.62, "kg/m", "axial drag X_{u|u|}"),
        "Y_vv": _p(
            -1310.0, "kg/m", "crossflow drag Y_{v|v|} (as published: 10x Z_{w|w|}, see docs)"
        ),
        "Y_rr": _p(0.632, "kg m/rad^2", "crossflow drag Y_{r|r|}"),
        "Z_ww": _p(-131.0, "kg/m", "crossflow drag Z_{w|w|}"),
        "Z_qq": _p(-0.632, "kg m/rad^2", "crossflow drag Z_{q|q|}"),
        "M_ww": _p(3.18, "kg", "crossflow drag M_{w|w|}"),
        "M_qq": _p(-188.0, "kg m^2/rad^2", "crossflow drag M_{q|q|}"),
        "N_vv": _p(-3.18, "kg", "crossflow drag N_{v|v|}"),
        "N_rr": _p(-94.0, "kg m^2/rad^2", "crossflow drag N_{r|r|}"),
        "K_pp": _p(-0.130, "kg m^2/rad^2", "rolling drag K_{p|p|}"),
        # --- combined terms: added-mass cross terms, body lift, fin lift (Prestero Ch. 4) ---
        "X_wq": _p(-35.5, "kg/rad", "added-mass cross term"),
        "X_qq": _p(-1.93, "kg m/rad", "added-mass cross term"),
        "X_vr": _p(35.5, "kg/rad", "added-mass cross term"),
        "X_rr": _p(-1.93, "kg m/rad", "added-mass cross term"),
        "Y_ur": _p(5.22, "kg/rad", "added mass cross term and fin lift"),
        "Y_wp": _p(35.5, "kg/rad", "added-mass cross term"),
        "Y_pq": _p(1.93, "kg m/rad", "added-mass cross term"),
        "Y_uv": _p(-28.6, "kg/m", "body and fin lift"),
        "Z_uq": _p(-5.22, "kg/rad", "added mass cross term and fin lift"),
        "Z_vp": _p(-35.5, "kg/rad", "added-mass cross term"),
        "Z_rp": _p(1.93, "kg/rad", "added-mass cross term"),
        "Z_uw": _p(-28.6, "kg/m", "body and fin lift"),
        "M_uw": _p(24.0, "kg", "body and fin lift and Munk moment (destabilising)"),
        "M_uq": _p(-2.00, "kg m/rad", "added mass cross term and fin lift"),
        "M_vp": _p(-1.93, "kg m/rad", "added-mass cross term"),
        "M_rp": _p(4.86, "kg m^2/rad^2", "added-mass cross term"),
        "N_uv": _p(-24.0, "kg", "body and fin lift and Munk moment"),
        "N_ur": _p(-2.00, "kg m/rad", "added mass cross term and fin lift"),
        "N_wp": _p(-1.93, "kg m/rad", "added-mass cross term"),
        "N_pq": _p(-4.86, "kg m^2/rad^2", "added-mass cross term"),
        # --- fin lift (Prestero Ch. 4 "Control fin forces and moments") ---
        "Y_uudr": _p(9.64, "kg/(m rad)", "rudder lift force"),
        "Z_uuds": _p(-9.64, "kg/(m rad)", "stern-plane lift force"),
        "M_uuds": _p(-6.15, "kg/rad", "stern-plane pitch moment"),
        "N_uudr": _p(-6.15, "kg/rad", "rudder yaw moment"),
        # --- propulsion (Prestero Ch. 4 "Propulsion model") ---
        "X_prop": _p(3.86, "N", "nominal propeller thrust (cruise, ~1.5 m/s)"),
        "K_prop": _p(
            -0.543,
            "N m",
            "propeller roll torque at X_prop; scaled linearly with the commanded thrust "
            "(torque and thrust both ~ n^2)",
        ),
        # --- actuator limits ---
        "delta_max": _p(13.6 * _DEG, "rad", "fin (rudder and stern plane) saturation, 13.6 deg"),
        "delta_rate_max": _p(
            30.0 * _DEG,
            "rad/s",
            "fin slew-rate limit, 30 deg/s; Prestero gives no servo rate: typical small-AUV "
            "fin servo value, set to 0 or a large value to disable",
            source="assumption",
        ),
        "thrust_min": _p(
            0.0,
            "N",
            "minimum thrust (no reverse: REMUS propeller is not used astern)",
            source="assumption",
        ),
        "thrust_max": _p(
            9.0,
            "N",
            "maximum thrust; with X_uu gives a top speed of sqrt(9/1.62) = 2.36 m/s, "
            "close to the REMUS 100 rated maximum of about 2.3-2.5 m/s",
            source="assumption",
        ),
        # --- environment ---
        "rho": _p(
            1030.0,
            "kg/m^3",
            "sea-water density (for reference; the coefficients are dimensional)",
            source="standard sea water",
        ),
        "g": _p(9.81, "m/s^2", "gravitational acceleration", source="standard"),
    }
)


@dataclass(frozen=True)
class Parameters(Mapping[str, float]):
    """An immutable name -> value mapping (SI units) built from :data:`REMUS100` plus overrides."""

    values: Mapping[str, float]
    overrides: Mapping[str, float] = field(default_factory=dict)

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.values)

    def __len__(self) -> int:
        return len(self.values)

    def __hash__(self) -> int:  # usable as a cache key
        return hash(tuple(sorted(self.values.items())))

    def with_overrides(self, **overrides: float) -> Parameters:
        """Return a copy with some values replaced (names as in :data:`REMUS100`)."""
        merged = dict(self.overrides)
        merged.update(overrides)
        return remus100_parameters(**merged)

    def fingerprint(self) -> str:
        """A stable text form of all values (for content hashes)."""
        return ";".join(f"{k}={self.values[k]!r}" for k in sorted(self.values))


class UnknownParameterError(KeyError):
    """Raised for an override whose name is not a model parameter."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0])


#: parameters that only make physical sense above zero
POSITIVE = ("W", "B", "m", "I_xx", "I_yy", "I_zz", "rho", "g")


def remus100_parameters(**overrides: float) -> Parameters:
    """The REMUS 100 set with optional overrides by name, e.g. ``remus100_parameters(B=299)``."""
    values = {k: p.value for k, p in REMUS100.items()}
    for name, val in overrides.items():
        if name not in values:
            close = difflib.get_close_matches(name, list(values), n=3)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise UnknownParameterError(
                f"unknown model parameter {name!r}{hint} (list them with `auvctl params`)"
            )
        fval = float(val)
        if not math.isfinite(fval):
            raise ValueError(f"model parameter {name} must be finite, got {val!r}")
        values[name] = fval
    for name in POSITIVE:
        if values[name] <= 0:
            p = REMUS100[name]
            raise ValueError(
                f"model parameter {name} ({p.description}, {p.unit}) must be positive, got "
                f"{values[name]:g}"
            )
    if values["delta_max"] <= 0:
        raise ValueError("model parameter delta_max must be positive")
    if values["thrust_max"] < values["thrust_min"]:
        raise ValueError("thrust_max must not be below thrust_min")
    return Parameters(values=values, overrides=dict(overrides))


def parse_overrides(items: list[str] | None) -> dict[str, float]:
    """Parse ``NAME=VALUE`` strings (as given to ``--set``) into a dict; raises ValueError."""
    out: dict[str, float] = {}
    for item in items or []:
        name, sep, text = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"--set expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(text)
        except ValueError:
            raise ValueError(f"--set {name.strip()}: {text!r} is not a number") from None
    return out
