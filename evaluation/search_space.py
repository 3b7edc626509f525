"""The declared search spaces of ``auvctl tune``: one place, every range with its reason.

A method tunes in its *family*'s space (:data:`FAMILY`): flat ``ppo`` in the shared PPO
knobs, ``hdao`` in those plus the hierarchy's own, ``capf-td3`` in TD3's.  The ablations
(``hdao-co``, ``hdao-dcpa``, ``hdao-tcpa``) and ``hdao-dr`` are not tuned: they take
HDAO's tuned settings and change only their one component; ``hdao-paper`` keeps the
paper's settings (docs/tuning.md).

A :class:`Param` is sampled by name from an Optuna trial and mapped to training settings
(``auvctl train --set`` keys) by :func:`to_settings`; the current defaults are a point of
every space (:func:`default_params`), so a study's first trial is the untuned method.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

#: network widths, as categorical choices (Optuna's categories must be plain values)
WIDTHS = {"128-128": (128, 128), "256-128-128": (256, 128, 128), "512-256-256": (512, 256, 256)}


@dataclass(frozen=True)
class Param:
    """One tuned knob: ``kind`` float / int / categorical, ``low``..``high`` (or
    ``choices``), ``log`` scale, the current default and why the range is what it is."""

    name: str
    kind: str
    low: float = 0.0
    high: float = 0.0
    log: bool = False
    choices: tuple[Any, ...] = ()
    default: Any = None
    reason: str = ""

    def suggest(self, trial: Any) -> Any:
        """The value ``trial`` (an ``optuna.Trial``) samples for this knob."""
        if self.kind == "categorical":
            return trial.suggest_categorical(self.name, list(self.choices))
        if self.kind == "int":
            return trial.suggest_int(self.name, int(self.low), int(self.high), log=self.log)
        return trial.suggest_float(self.name, self.low, self.high, log=self.log)

    def contains(self, value: Any) -> bool:
        """Is ``value`` a point of this knob's range?"""
        if self.kind == "categorical":
            return value in self.choices
        return self.low <= value <= self.high


PPO_SHARED: tuple[Param, ...] = (
    Param("lr", "float", 1e-4, 1e-3, log=True, default=3e-4,
          reason="every network's Adam step size; 3e-4 is PPO's common default, the paper's "
          "1e-4 / 2.5e-4 lies inside; above 1e-3 PPO with minibatch 1,024 diverges"),
    Param("ent_coef", "float", 0.0, 0.01, default=0.0,
          reason="entropy bonus of the Gaussian policy; 0 (SB3's default) to 0.01 (Atari's)"),
    Param("clip", "float", 0.1, 0.3, default=0.2,
          reason="PPO's ratio clip; 0.1-0.3 is the range Schulman et al. and SB3 use"),
    Param("gae_lambda", "float", 0.9, 0.99, default=0.95,
          reason="GAE's bias-variance trade-off; 0.95 default, 0.9-0.99 the usual range"),
    Param("caps_temporal", "float", 0.0, 0.3, default=0.1,
          reason="CAPS temporal smoothness (Mysore et al. 2021); 0 switches it off, the "
          "paper's values are of order 0.1-1 for normalised actions"),
    Param("caps_spatial", "float", 0.0, 0.2, default=0.05,
          reason="CAPS spatial smoothness; 0 off, up to four times the default"),
    Param("width", "categorical", choices=tuple(WIDTHS), default="256-128-128",
          reason="the (low-level) actor's and critic's hidden layers; the paper's "
          "(256, 128, 128), one smaller and one larger"),
)  # fmt: skip

HIERARCHY: tuple[Param, ...] = (
    Param("subgoal_lead", "float", 8.0, 128.0, log=True, default=64.0,
          reason="m: the default subgoal's distance along the line of sight; 8-128 m "
          "spans the leads tried by hand (the mission box is 120 m wide)"),
    Param("macro_steps", "int", 5, 20, default=10,
          reason="decisions per high-level step (0.5 s each): 2.5-10 s, around the "
          "paper's T = 10"),
    Param("curiosity", "float", 1e-3, 0.1, log=True, default=0.01,
          reason="lambda of R_aug = (1 - lambda) R + lambda R_bonus; the paper gives none"),
)  # fmt: skip

TD3: tuple[Param, ...] = (
    Param("learning_rate", "float", 1e-4, 3e-3, log=True, default=1e-3,
          reason="actor and critic step size; 1e-3 is TD3's published default"),
    Param("target_policy_noise", "float", 0.1, 0.4, default=0.2,
          reason="target policy smoothing; 0.2 published, half to twice"),
    Param("tau", "float", 1e-3, 2e-2, log=True, default=0.005,
          reason="Polyak averaging of the target networks; 0.005 published"),
    Param("batch_size", "categorical", choices=(128, 256, 512), default=256,
          reason="minibatch of the critic's regression; 256 published (SB3: 256)"),
)  # fmt: skip

#: each tuned family's space
SPACES: dict[str, tuple[Param, ...]] = {
    "ppo": PPO_SHARED,
    "hdao": PPO_SHARED + HIERARCHY,
    "capf-td3": TD3,
}

#: method -> the family whose tuned settings it trains with (None: not tuned)
FAMILY: dict[str, str | None] = {
    "ppo": "ppo",
    "hdao": "hdao",
    "hdao-co": "hdao",
    "hdao-dcpa": "hdao",
    "hdao-tcpa": "hdao",
    "hdao-dr": "hdao",
    "hdao-paper": None,
    "capf-td3": "capf-td3",
}


def space(family: str) -> tuple[Param, ...]:
    """The search space of ``family`` (a key of :data:`SPACES`)."""
    if family not in SPACES:
        raise ValueError(f"no search space for {family!r}; tunable: {', '.join(SPACES)}")
    return SPACES[family]


def default_params(family: str) -> dict[str, Any]:
    """The current defaults as a point of the space (the untuned method)."""
    return {p.name: p.default for p in space(family)}


def suggest(trial: Any, family: str) -> dict[str, Any]:
    """One sample of every knob of ``family``'s space from ``trial``."""
    return {p.name: p.suggest(trial) for p in space(family)}


def to_settings(family: str, params: dict[str, Any]) -> dict[str, Any]:
    """Tuned knobs -> training settings (``auvctl train --set`` keys)."""
    out = dict(params)
    if family in ("ppo", "hdao"):
        lr = out.pop("lr")
        out.update(lr_actor=lr, lr_critic=lr, lr_high_actor=lr, lr_high_critic=lr)
        hidden = WIDTHS[out.pop("width")]
        out.update(actor_hidden=list(hidden), critic_hidden=list(hidden))
    return out
