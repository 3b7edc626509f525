"""Method names -> controller factories, resolved lazily.

Built-in methods point at ``module:function`` strings, so listing them imports nothing;
third-party controllers join through the entry-point group ``auvctl.controllers``
(``name = "package.module:factory"``, see docs/controllers.md).  A factory takes keyword
options and returns a :class:`~auvctl.control.Controller`.  A method whose code or
weights do not exist yet raises :class:`MethodUnavailable` with a one-line reason.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from auvctl.control.base import Controller, MethodUnavailable
from auvctl.evaluation.episodes import METHOD_NAME, METHOD_NAME_TEXT

__all__ = [
    "BUILTIN",
    "ENTRY_POINT_GROUP",
    "MethodSpec",
    "MethodUnavailable",
    "available_methods",
    "resolve",
    "seed_methods",
    "split_seed",
]

ENTRY_POINT_GROUP = "auvctl.controllers"

#: the paper's methods and the reference controller, in report order
BUILTIN: dict[str, str] = {
    "hdao": "auvctl.hdao.methods:make_hdao",
    "rmpc": "auvctl.baselines.rmpc:make_controller",
    "capf-td3": "auvctl.baselines.capf_td3:make_controller",
    "hdao-co": "auvctl.hdao.methods:make_hdao_co",
    "ppo": "auvctl.hdao.methods:make_ppo",
    "hdao-dcpa": "auvctl.hdao.methods:make_hdao_dcpa",
    "hdao-tcpa": "auvctl.hdao.methods:make_hdao_tcpa",
    "hdao-paper": "auvctl.hdao.methods:make_hdao_paper",
    "hdao-dr": "auvctl.hdao.methods:make_hdao_dr",
    "apf": "auvctl.baselines.apf:make_controller",
}
#: ``METHOD+shield`` is METHOD under the safety layer (:mod:`auvctl.control.shield`) with
#: the ``apf`` fallback; any method takes it, and these methods' shielded forms are
#: built-ins (listed right after them, so ``all`` runs them)
SHIELD_SUFFIX = "+shield"
SHIELD_FALLBACK = "apf"
SHIELDED = ("hdao",)
_SHIELD_TARGET = "auvctl.evaluation.registry:make_shielded"


@dataclass(frozen=True)
class MethodSpec:
    """A resolvable method: name, ``module:function`` target, options for the factory."""

    name: str
    target: str
    options: dict[str, Any] = field(default_factory=dict)

    def load_factory(self) -> Callable[..., Controller]:
        mod_name, _, func = self.target.partition(":")
        try:
            mod = importlib.import_module(mod_name)
        except ImportError as exc:
            raise MethodUnavailable(
                f"{self.name} unavailable: cannot import {mod_name} ({exc})"
            ) from None
        fn = getattr(mod, func, None)
        if fn is None:
            raise MethodUnavailable(
                f"{self.name} unavailable: not implemented yet ({self.target} missing)"
            )
        return fn  # type: ignore[no-any-return]

    def make(self) -> Controller:
        """Build the controller (raises MethodUnavailable)."""
        ctrl = self.load_factory()(**self.options)
        if not isinstance(ctrl, Controller):
            raise MethodUnavailable(
                f"{self.name} unavailable: its factory did not return an auvctl Controller"
            )
        return ctrl


def _entry_points() -> dict[str, str]:
    out: dict[str, str] = {}
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        out[ep.name] = ep.value
    return out


def available_methods() -> dict[str, str]:
    """Every known method name -> target (built-ins first, then entry points; a plugin
    may not take a name of the form ``LEARNED-seedS``, which names a training seed, nor
    ``NAME+shield``, which names a method under the safety layer)."""
    methods: dict[str, str] = {}
    for name, target in BUILTIN.items():
        methods[name] = target
        if name in SHIELDED:
            methods[name + SHIELD_SUFFIX] = _SHIELD_TARGET
    for name, target in _entry_points().items():
        if not METHOD_NAME.fullmatch(name):
            _warn_once(f"auvctl: plug-in method {name!r} ignored: a name has {METHOD_NAME_TEXT}")
        elif split_seed(name)[1] is None and not name.endswith(SHIELD_SUFFIX):
            methods.setdefault(name, target)
    return methods


_WARNED: set[str] = set()


def _warn_once(line: str) -> None:
    if line not in _WARNED:
        _WARNED.add(line)
        import sys

        print(line, file=sys.stderr)


def _seeded() -> tuple[str, ...]:
    from auvctl.commands.train import TRAINERS

    return tuple(m for m in BUILTIN if m in TRAINERS)


#: the learned methods (``auvctl train``'s), whose every training seed ships
#: (``models/METHOD/seeds/seedS``), in report order
SEEDED = _seeded()
_SEED_SUFFIX = re.compile(r"^(?P<base>.+)-seed(?P<seed>\d+)$")


def split_seed(name: str) -> tuple[str, int | None]:
    """``"hdao-seed3"`` -> ``("hdao", 3)``, ``"hdao-seed3+shield"`` -> ``("hdao+shield",
    3)``; any other name -> ``(name, None)``."""
    if name.endswith(SHIELD_SUFFIX):
        base, seed = split_seed(name.removesuffix(SHIELD_SUFFIX))
        return base + SHIELD_SUFFIX, seed
    m = _SEED_SUFFIX.match(name)
    if m and m["base"] in SEEDED:
        return m["base"], int(m["seed"])
    return name, None


def seed_methods(models: Path | None = None) -> list[str]:
    """``METHOD-seedS`` for every shipped seed policy of every learned method, in order,
    then ``METHOD-seedS+shield`` for those of the methods in :data:`SHIELDED`."""
    from auvctl.training.models import models_dir, seed_policy_path

    root = models or models_dir()
    out = []
    for m in SEEDED:
        seeds = sorted(int(p.name[4:]) for p in (root / m / "seeds").glob("seed*")
                       if p.name[4:].isdigit())  # fmt: skip
        out += [f"{m}-seed{s}" for s in seeds if seed_policy_path(m, s, root).with_suffix(
            ".json").exists()]  # fmt: skip
    shielded = [f"{n}{SHIELD_SUFFIX}" for n in out if split_seed(n)[0] in SHIELDED]
    return out + shielded


def make_shielded(primary: str, **shield: Any) -> Controller:
    """``primary`` (a method name) under the safety layer with the ``apf`` fallback;
    ``shield``: :class:`~auvctl.control.shield.ShieldConfig` fields (m, s)."""
    from auvctl.control.shield import Shield, ShieldConfig

    try:
        cfg = ShieldConfig(**shield)
    except TypeError as exc:
        raise TypeError(f"not a safety-layer setting ({exc})") from None
    inner = resolve(primary).make()  # MethodUnavailable propagates: no weights, no layer
    ctrl = Shield(inner, resolve(SHIELD_FALLBACK).make(), cfg)
    ctrl.name = primary + SHIELD_SUFFIX  # type: ignore[misc]
    sha = getattr(inner, "weights_sha256", None)
    if sha is not None:
        ctrl.weights_sha256 = sha  # type: ignore[attr-defined]
    return ctrl


def resolve(name: str, options: dict[str, Any] | None = None) -> MethodSpec:
    """The spec of method ``name`` (ValueError for an unknown name).  ``METHOD-seedS`` is
    a learned method with the policy of its training seed S; ``METHOD+shield`` is METHOD
    under the safety layer."""
    if not isinstance(name, str) or len(name) > 100 or not METHOD_NAME.fullmatch(name):
        raise ValueError(f"method name {name!r} is not allowed; use {METHOD_NAME_TEXT}")
    if name.endswith(SHIELD_SUFFIX) and len(name) > len(SHIELD_SUFFIX):
        primary = name[: -len(SHIELD_SUFFIX)]
        if primary.endswith(SHIELD_SUFFIX):
            raise ValueError(f"unknown method {name!r}: a method takes the safety layer once")
        resolve(primary)  # an unknown primary is an unknown method
        if options and "primary" in options:
            raise ValueError(f"{name}: its method is named by the name, not by an option")
        return MethodSpec(name, _SHIELD_TARGET, {"primary": primary, **(options or {})})
    methods = available_methods()
    base, seed = split_seed(name)
    if name not in methods and seed is not None and base in methods:
        from auvctl.training.models import seed_policy_path

        weights = str(seed_policy_path(base, seed))
        return MethodSpec(name, methods[base], {"weights": weights, **(options or {})})
    if name not in methods:
        raise ValueError(f"unknown method {name!r}; known: {', '.join(methods)}")
    return MethodSpec(name, methods[name], dict(options or {}))
