"""Checks of a policy file before a controller uses it.

A policy file is the safetensors tensors and the JSON sidecar of
:mod:`auvctl.training.checkpoint`.  Loading one never executes code, but its sidecar could
still change what is evaluated, and its tensors could have shapes that numpy silently
broadcasts.  So, before use:

* the sidecar's environment settings may only say how the policy observes and what it was
  rewarded for (:data:`POLICY_ENV_KEYS`), never the world (scenario, obstacles, currents,
  time limit, start and goal);
* :func:`policy_identity` hashes the tensors *and* the sidecar's metadata, and
  ``auvctl compare`` puts it into every episode's hash: another configuration in the same
  file name is another method instance, never mixed into the same results;
* every network layer has the shape its configuration implies, a floating dtype and
  finite values; the observation statistics have the observation's length and a positive
  variance.

Every failure is one :class:`~auvctl.training.checkpoint.CheckpointError` line that names
the file, what is wrong and what was expected.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from typing import Any

import numpy as np

from auvctl.training.checkpoint import CheckpointError

#: the environment settings a policy may carry into its evaluation (docs/training.md)
POLICY_ENV_KEYS = ("risk", "risk_config", "observation", "reward")


def policy_identity(sidecar: dict[str, Any]) -> str:
    """SHA-256 of the tensor file's hash and the sidecar's metadata (configuration, sizes)."""
    doc = {"tensors": sidecar.get("tensors_sha256"), "meta": sidecar.get("meta")}
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()


def open_policy(weights: Any, config_cls: Any) -> tuple[dict[str, np.ndarray], dict[str, Any],
                                                        dict[str, Any], Any, str]:  # fmt: skip
    """Load a policy file: (tensors, sidecar, meta, configuration as ``config_cls``, the
    sidecar's path for messages); every defect is one CheckpointError line."""
    from pathlib import Path

    from auvctl.training.checkpoint import load_checkpoint

    tensors, side = load_checkpoint(weights)
    where = f"{Path(weights).with_suffix('')}.json"
    meta = policy_meta(side, where)
    try:
        config = config_cls.from_dict(meta["config"])
    except (KeyError, TypeError, ValueError, AttributeError) as exc:
        msg = f"{where}: meta.config is not a {config_cls.__name__} ({exc})"
        raise CheckpointError(msg) from None
    return tensors, side, meta, config, where


def policy_meta(sidecar: dict[str, Any], where: str) -> dict[str, Any]:
    """The sidecar's ``meta`` with a mapping ``config`` and a positive integer ``obs_dim``."""
    meta = sidecar.get("meta")
    if not isinstance(meta, dict) or not isinstance(meta.get("config"), dict):
        raise CheckpointError(f"{where}: no meta.config in the sidecar (not a policy file)")
    obs_dim = meta.get("obs_dim")
    if not isinstance(obs_dim, int) or isinstance(obs_dim, bool) or not 0 < obs_dim < 100_000:
        raise CheckpointError(f"{where}: meta.obs_dim is {obs_dim!r} (expected a positive int)")
    return meta


def policy_env(env: Any, where: str) -> dict[str, Any]:
    """The environment settings of a policy, refused where they would change the world."""
    if not isinstance(env, dict):
        raise CheckpointError(f"{where}: meta.config.env is {type(env).__name__}, not a mapping")
    bad = sorted(set(env) - set(POLICY_ENV_KEYS))
    if bad:
        raise CheckpointError(
            f"{where}: meta.config.env sets {', '.join(map(str, bad))}, which a policy may not "
            f"change (it may set only {', '.join(POLICY_ENV_KEYS)})"
        )
    return dict(env)


def policy_observation_size(env: dict[str, Any], where: str) -> int:
    """The observation length of the environment a policy's settings describe."""
    from auvctl.env.config import make_config
    from auvctl.env.engine import observation_size

    try:
        return observation_size(make_config(**env).observation.k_nearest)
    except (TypeError, ValueError) as exc:
        raise CheckpointError(f"{where}: meta.config.env is not usable ({exc})") from None


def check_count(value: Any, name: str, where: str, lo: int = 1, hi: int = 10_000) -> int:
    """An integer setting within [lo, hi]."""
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise CheckpointError(f"{where}: {name} is {value!r} (expected an integer {lo}..{hi})")
    return value


def _tensor(tensors: dict[str, np.ndarray], key: str, shape: tuple[int, ...], where: str):
    a = tensors.get(key)
    if a is None:
        raise CheckpointError(f"{where}: tensor {key} is missing")
    if a.dtype.kind != "f":
        raise CheckpointError(f"{where}: tensor {key} has dtype {a.dtype} (expected float)")
    if a.shape != shape:
        raise CheckpointError(f"{where}: tensor {key} has shape {a.shape} (expected {shape})")
    if not np.isfinite(a).all():
        raise CheckpointError(f"{where}: tensor {key} holds NaN or inf")
    return a


def check_mlp(
    tensors: dict[str, np.ndarray],
    keys: Sequence[str],
    sizes: Sequence[int],
    where: str,
) -> None:
    """Linear layers ``keys[k]`` (torch layout: weight (out, in), bias (out,)) of widths
    ``sizes`` = (inputs, hidden..., outputs)."""
    if len(keys) != len(sizes) - 1:
        raise CheckpointError(f"{where}: {len(keys)} layers for {len(sizes) - 1} expected")
    for k, key in enumerate(keys):
        _tensor(tensors, f"{key}.weight", (sizes[k + 1], sizes[k]), where)
        _tensor(tensors, f"{key}.bias", (sizes[k + 1],), where)


def check_layers(
    tensors: dict[str, np.ndarray], prefix: str, n_in: int, hidden: Sequence[int], where: str
) -> list[str]:
    """The body ``prefix{0,2,4...}`` of an ``mlp((n_in, *hidden))``: checked, keys returned."""
    keys = [f"{prefix}{2 * k}" for k in range(len(hidden))]
    extra = {
        k.rsplit(".", 1)[0] for k in tensors if k.startswith(prefix) and k.endswith(".weight")
    } - set(keys)
    if extra:
        raise CheckpointError(
            f"{where}: unexpected layers {', '.join(sorted(extra))} (expected {len(hidden)} "
            f"hidden layers of {tuple(hidden)})"
        )
    check_mlp(tensors, keys, (n_in, *hidden), where)
    return keys


def check_rms(tensors: dict[str, np.ndarray], n: int, where: str) -> None:
    """Observation statistics ``rms.mean``/``rms.var`` of length ``n``, variance > 0."""
    _tensor(tensors, "rms.mean", (n,), where)
    var = _tensor(tensors, "rms.var", (n,), where)
    if not (var > 0).all():
        raise CheckpointError(f"{where}: rms.var has values <= 0 (expected a positive variance)")


def as_list(value: Any, name: str, where: str) -> list[int]:
    """A list of positive layer widths."""
    if not isinstance(value, list | tuple) or not value:
        raise CheckpointError(f"{where}: {name} is {value!r} (expected a list of layer widths)")
    return [check_count(v, name, where, 1, 100_000) for v in value]
