"""Counter-based Gaussian noise: ``normal(key, step, index)`` without generator state.

Moving obstacles and current fluctuations need fresh random numbers at every step of
every environment of a batch.  Drawing them from per-environment generators in a Python
loop is slow, and pre-drawing a whole episode costs memory.  Here a noise sample is a
pure function of (episode key, step, index) -- splitmix64 hashing, then Box-Muller --
so an episode is the same whether it runs alone or in a batch of 1,024.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S11 = np.uint64(11)
_INV53 = 1.0 / float(1 << 53)


def _splitmix64(z: np.ndarray) -> np.ndarray:
    with np.errstate(over="ignore"):
        z = z + _GOLDEN
        z = (z ^ (z >> _S30)) * _M1
        z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


def uniform01(key: np.ndarray, step: np.ndarray, index: np.ndarray) -> np.ndarray:
    """Uniform samples in (0, 1): ``key`` and ``step`` (N, 1), ``index`` (M,) -> (N, M)."""
    with np.errstate(over="ignore"):
        mixed = index + step.astype(np.uint64) * np.uint64(0x100000001B3)
        z = _splitmix64(key ^ _splitmix64(mixed))
    return ((z >> _S11).astype(np.float64) + 0.5) * _INV53


def normal(key: np.ndarray, step: np.ndarray | int, m: int) -> np.ndarray:
    """Standard normal samples (N, m) for episode keys ``key`` (N,) at ``step`` (N,) or scalar."""
    k = np.asarray(key, dtype=np.uint64).reshape(-1, 1)
    st = np.broadcast_to(np.asarray(step, dtype=np.int64).reshape(-1, 1), k.shape)
    idx = np.arange(2 * m, dtype=np.uint64)
    u = uniform01(k, st, idx)
    u1, u2 = u[:, :m], u[:, m:]
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
