"""Checkpoints in a safe format: tensors in safetensors, everything else in a JSON sidecar.

``save_checkpoint(base, tensors, meta)`` writes ``base.safetensors`` and ``base.json``.
The sidecar holds the format tag, the SHA-256 of the tensor file, versions, the git
commit and the caller's metadata (configuration, spaces as plain data, seeds, step
counters, RNG states...).  Loading parses JSON and safetensors only, so a crafted file
cannot execute code (SB3's ``PPO.load`` unpickles and can), and a tensor file whose hash
does not match its sidecar is rejected.

Nested training state (a torch optimizer's ``state_dict``, RNG states) goes through
:func:`flatten_state` / :func:`unflatten_state`: tensors move to the safetensors file,
the structure stays in JSON.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import signal
import time
from pathlib import Path
from typing import Any

import numpy as np

from auvctl.provenance import git_commit
from auvctl.safeio import MIB, UnsafeFile, read_capped

FORMAT = "auvctl-checkpoint/1"


SIDECAR_CAP = 4 * MIB  # bytes: a sidecar is settings and counters (a policy's: ~2 KiB)
TENSORS_CAP = 2048 * MIB  # bytes: a training checkpoint with its replay buffer


class CheckpointError(ValueError):
    """A checkpoint that cannot be used (missing, corrupt, tampered, wrong format)."""


def _paths(base: str | Path) -> tuple[Path, Path]:
    b = Path(base)
    if b.suffix in (".json", ".safetensors"):
        b = b.with_suffix("")
    return b.with_name(b.name + ".safetensors"), b.with_name(b.name + ".json")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _versions() -> dict[str, str]:
    from auvctl import __version__

    v = {"auvctl": __version__, "python": platform.python_version(), "numpy": np.__version__}
    for mod in ("torch", "stable_baselines3", "gymnasium"):
        try:
            v[mod] = __import__(mod).__version__
        except ImportError:
            pass
    return v


def _to_numpy(x: Any) -> np.ndarray:
    if hasattr(x, "detach"):  # torch tensor
        x = x.detach().cpu().numpy()
    a = np.ascontiguousarray(x)
    if a.dtype == object:
        raise CheckpointError("object arrays cannot be stored in a checkpoint")
    return a


def save_checkpoint(base: str | Path, tensors: dict[str, Any], meta: dict[str, Any]) -> Path:
    """Write ``base.safetensors`` and ``base.json`` atomically; returns the JSON path."""
    from safetensors.numpy import save_file

    st_path, js_path = _paths(base)
    st_path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: _to_numpy(v) for k, v in tensors.items()}
    tmp_st = st_path.with_name(st_path.name + ".tmp")
    save_file(arrays, str(tmp_st))
    sidecar = {
        "format": FORMAT,
        "tensors_file": st_path.name,
        "tensors_sha256": _sha256(tmp_st),
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "versions": _versions(),
        "git_commit": git_commit(),
        "meta": meta,
    }
    tmp_js = js_path.with_name(js_path.name + ".tmp")
    tmp_js.write_text(json.dumps(sidecar, indent=1, sort_keys=True, allow_nan=False) + "\n")
    for p in (tmp_st, tmp_js):
        with p.open("rb") as fh:
            os.fsync(fh.fileno())
    # the two renames are one commit: Ctrl-C or a terminating parent waits until both are done
    # (a tensor file beside an older sidecar would fail its hash check and never resume)
    held = {signal.SIGINT, signal.SIGTERM}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        os.replace(tmp_st, st_path)
        os.replace(tmp_js, js_path)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)
    return js_path


def load_checkpoint(base: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(tensors, sidecar) of a checkpoint; raises :class:`CheckpointError` with the reason."""
    from safetensors import SafetensorError
    from safetensors.numpy import load

    st_path, js_path = _paths(base)
    if not js_path.exists() or not st_path.exists():
        raise CheckpointError(
            f"checkpoint {Path(base)} is incomplete: need {js_path.name} and {st_path.name}"
        )
    try:
        sidecar = json.loads(read_capped(js_path, SIDECAR_CAP).decode("utf-8"))
    except UnsafeFile as exc:
        raise CheckpointError(str(exc)) from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{js_path} is not valid JSON ({exc})") from None
    except RecursionError:
        raise CheckpointError(f"{js_path} nests too deeply to be a checkpoint sidecar") from None
    if not isinstance(sidecar, dict) or sidecar.get("format") != FORMAT:
        raise CheckpointError(
            f"{js_path} is not an auvctl checkpoint (format "
            f"{sidecar.get('format') if isinstance(sidecar, dict) else None!r})"
        )
    try:
        data = read_capped(st_path, TENSORS_CAP)
    except UnsafeFile as exc:
        raise CheckpointError(str(exc)) from None
    digest = hashlib.sha256(data).hexdigest()  # the bytes loaded are the bytes checked
    if digest != sidecar.get("tensors_sha256"):
        raise CheckpointError(
            f"{st_path} does not match its sidecar (SHA-256 {digest[:12]}... "
            f"expected {str(sidecar.get('tensors_sha256'))[:12]}...): "
            "the file was modified or corrupted"
        )
    try:
        tensors = load(data)
    except (SafetensorError, OSError, ValueError) as exc:
        raise CheckpointError(f"{st_path} cannot be read as safetensors ({exc})") from None
    return tensors, sidecar


def flatten_state(obj: Any, prefix: str, tensors: dict[str, Any]) -> Any:
    """JSON-able skeleton of ``obj``; tensors and arrays are moved into ``tensors``."""
    if hasattr(obj, "detach") or isinstance(obj, np.ndarray):
        key = f"{prefix}"
        tensors[key] = obj
        return {"__tensor__": key}
    if isinstance(obj, dict):
        return {
            "__dict__": [
                [
                    flatten_state(k, f"{prefix}.k{i}", tensors),
                    flatten_state(v, f"{prefix}.{i}", tensors),
                ]
                for i, (k, v) in enumerate(obj.items())
            ]
        }
    if isinstance(obj, list | tuple):
        items = [flatten_state(v, f"{prefix}.{i}", tensors) for i, v in enumerate(obj)]
        return {"__tuple__": items} if isinstance(obj, tuple) else items
    if isinstance(obj, np.generic):
        return obj.item()
    if obj is None or isinstance(obj, bool | int | float | str):
        return obj
    raise CheckpointError(f"cannot store {type(obj).__name__} at {prefix} in a checkpoint")


def unflatten_state(skel: Any, tensors: dict[str, np.ndarray], as_torch: bool = False) -> Any:
    """Inverse of :func:`flatten_state` (tensors as numpy, or torch with ``as_torch``)."""
    if isinstance(skel, dict):
        if "__tensor__" in skel:
            a = tensors[skel["__tensor__"]]
            if as_torch:
                import torch

                return torch.from_numpy(np.array(a))
            return a
        if "__dict__" in skel:
            return {
                unflatten_state(k, tensors, as_torch): unflatten_state(v, tensors, as_torch)
                for k, v in skel["__dict__"]
            }
        if "__tuple__" in skel:
            return tuple(unflatten_state(v, tensors, as_torch) for v in skel["__tuple__"])
    if isinstance(skel, list):
        return [unflatten_state(v, tensors, as_torch) for v in skel]
    return skel
