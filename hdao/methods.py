"""Registry factories of the learned methods of the HDAO family and flat PPO.

Weights ship under ``models/<method>/policy.{json,safetensors}``
(:mod:`auvctl.training.models`), or wherever ``weights=`` points.  Missing weights make
the method unavailable with a one-line reason, and ``auvctl compare`` runs the rest.
"""

from __future__ import annotations

from pathlib import Path

from auvctl.control.base import Controller, MethodUnavailable
from auvctl.hdao.policy import HDAOController, PolicyController
from auvctl.training.checkpoint import CheckpointError
from auvctl.training.models import missing_weights, policy_path


def _load(method: str, weights: str | Path | None, cls: type[PolicyController]) -> Controller:
    path = policy_path(method, weights)
    if not path.with_name(path.name + ".json").exists():
        raise MethodUnavailable(missing_weights(method, path))
    try:
        ctrl = cls(path)
    except CheckpointError as exc:
        raise MethodUnavailable(f"{method} unavailable: {exc}") from None
    ctrl.name = method  # type: ignore[misc]
    return ctrl


def make_ppo(weights: str | Path | None = None) -> Controller:
    """The flat PPO baseline with its shipped (or given) weights."""
    return _load("ppo", weights, PolicyController)


def make_hdao(weights: str | Path | None = None) -> Controller:
    """HDAO (CTI in observation and reward)."""
    return _load("hdao", weights, HDAOController)


def make_hdao_co(weights: str | Path | None = None) -> Controller:
    """HDAO-CO: no CTI in the observation, a plain distance penalty for avoidance."""
    return _load("hdao-co", weights, HDAOController)


def make_hdao_dcpa(weights: str | Path | None = None) -> Controller:
    """HDAO with a DCPA-based risk in place of the CTI."""
    return _load("hdao-dcpa", weights, HDAOController)


def make_hdao_tcpa(weights: str | Path | None = None) -> Controller:
    """HDAO with a TCPA-based risk in place of the CTI."""
    return _load("hdao-tcpa", weights, HDAOController)


def make_hdao_paper(weights: str | Path | None = None) -> Controller:
    """HDAO as the paper describes it: trained without the smoothness regularisation."""
    return _load("hdao-paper", weights, HDAOController)


def make_hdao_dr(weights: str | Path | None = None) -> Controller:
    """HDAO trained with domain randomisation (``hdao/config.py: DOMAIN_RANDOMISATION``)."""
    return _load("hdao-dr", weights, HDAOController)
