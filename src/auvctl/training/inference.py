"""Fast inference of trained MLP policies with numpy (no torch needed at run time).

A learned controller's decision is a few small matrix products; torch's per-call overhead
(50-70 us eager, 170-330 us through SB3's ``predict``, measured here) dwarfs them.  The
weights are read from a safe checkpoint (:mod:`auvctl.training.checkpoint`) into float32
numpy arrays and evaluated directly (`auvctl bench train` prints the decision times).

One sample at a time (the per-decision hot path) runs through :func:`dense_chain`, a
numba kernel: numpy's ~1 us overhead per call, three calls per layer, cost more than the
arithmetic.  The kernel accumulates ``y += x_i W_i`` row by row in a fixed order (no
reassociation), so its results do not depend on the CPU's vector width.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from auvctl import numerics
from auvctl.kernels import HAVE_NUMBA, njit

ACTIVATIONS = {
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": lambda x: numerics.tanh(x).astype(x.dtype),  # libm: CPU-independent
    "identity": lambda x: x,
}


@njit(cache=True)
def dense_chain(x, ws, bs, hs):  # type: ignore[no-untyped-def]
    """ReLU MLP on one input: ``hs[k] = W_k^T act(hs[k-1]) + b_k`` (``ws[k]`` of shape
    (in, out), float32); ReLU between layers, none after the last; returns ``hs[-1]``.

    Row-wise accumulation (``h += x_i * W[i]``) vectorises over the outputs without
    reordering any sum, and skips the inputs that ReLU zeroed."""
    h = x
    n = len(ws)
    for k in range(n):
        w = ws[k]
        out = hs[k]
        out[:] = bs[k]
        for i in range(w.shape[0]):
            xi = h[i]
            if k > 0 and xi <= 0.0:  # ReLU of the previous layer
                continue
            row = w[i]
            for j in range(w.shape[1]):
                out[j] += xi * row[j]
        h = out
    return h


@njit(cache=True)
def normalise_into(obs, mean, inv, clip, buf):  # type: ignore[no-untyped-def]
    """``buf[:n] = clip((obs - mean) * inv, -clip, clip)`` in float32 (n = len(mean))."""
    for i in range(mean.shape[0]):
        v = np.float32(obs[i] - mean[i]) * inv[i]  # numpy's order: subtract, cast, scale
        buf[i] = min(max(v, -clip), clip)


@njit(cache=True)
def clipped_action(y, out):  # type: ignore[no-untyped-def]
    """``out = clip(y, -1, 1)`` as float64 (the environment's normalised action)."""
    for j in range(out.shape[0]):
        out[j] = min(max(np.float64(y[j]), -1.0), 1.0)
    return out


@njit(cache=True)
def policy_decision(obs, mean, inv, clip, buf, ws, bs, hs, out):  # type: ignore[no-untyped-def]
    """A flat policy's deterministic action: normalise, the MLP, clip to [-1, 1]."""
    normalise_into(obs, mean, inv, clip, buf)
    return clipped_action(dense_chain(buf, ws, bs, hs), out)


@dataclass
class NumpyMLP:
    """``y = W_n act(... act(W_1 x + b_1) ...) + b_n`` with weights as torch stores them
    (``W`` of shape (out, in))."""

    weights: Sequence[np.ndarray]
    biases: Sequence[np.ndarray]
    activation: str = "relu"
    output: str = "identity"
    dtype: type = np.float32  # torch trains in float32; float32 matvecs are also faster

    def __post_init__(self) -> None:
        if len(self.weights) != len(self.biases) or not self.weights:
            raise ValueError("an MLP needs as many weight matrices as bias vectors (>= 1)")
        for name in (self.activation, self.output):
            if name not in ACTIVATIONS:
                raise ValueError(
                    f"unknown activation {name!r}; choose from {', '.join(ACTIVATIONS)}"
                )
        self._wt = [np.ascontiguousarray(np.asarray(w, dtype=self.dtype).T) for w in self.weights]
        self._b = [np.asarray(b, dtype=self.dtype) for b in self.biases]
        self._buf = [np.empty(b.shape[0], dtype=self.dtype) for b in self._b]  # one sample
        self._zero = [np.zeros(b.shape[0], dtype=self.dtype) for b in self._b]
        for w, b in zip(self._wt, self._b, strict=True):
            if w.shape[1] != b.shape[0]:
                raise ValueError(f"weight {w.T.shape} and bias {b.shape} do not match")
        self._act = ACTIVATIONS[self.activation]
        self._out = ACTIVATIONS[self.output]
        # the compiled single-sample path: ReLU networks (every policy trained here)
        self._kernel = HAVE_NUMBA and self.activation == "relu" and self.dtype == np.float32
        self._x = np.empty(self._wt[0].shape[0], dtype=self.dtype)
        self._wt_t, self._b_t, self._buf_t = tuple(self._wt), tuple(self._b), tuple(self._buf)

    @property
    def in_features(self) -> int:
        return int(self._wt[0].shape[0])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs for one input (n_in,) or a batch (B, n_in); a single input reuses
        preallocated buffers (the per-decision hot path)."""
        if self._kernel and np.ndim(x) == 1:
            self._x[:] = x
            h = dense_chain(self._x, self._wt_t, self._b_t, self._buf_t)
            return (self._out(h) if self.output != "identity" else h).copy()
        h = np.asarray(x, dtype=self.dtype)
        single = h.ndim == 1
        last = len(self._wt) - 1
        relu = self.activation == "relu"
        for i, (w, b) in enumerate(zip(self._wt, self._b, strict=True)):
            if single:  # np.dot with out= and array operands: the fewest numpy overheads
                h = np.dot(h, w, out=self._buf[i])
            else:
                h = h @ w
            h += b
            if i == last:
                if self.output != "identity":
                    h = self._out(h)
            elif relu:
                np.maximum(h, self._zero[i] if single else 0.0, out=h)
            else:
                h = self._act(h)
        return h.copy() if single else h

    @classmethod
    def from_state_dict(
        cls,
        state: dict[str, np.ndarray],
        prefix: str,
        activation: str = "relu",
        output: str = "identity",
    ) -> NumpyMLP:
        """Build from torch ``nn.Sequential`` keys ``{prefix}{i}.weight`` / ``.bias``."""
        idx = sorted(
            {
                int(k[len(prefix) :].split(".")[0])
                for k in state
                if k.startswith(prefix) and k.endswith(".weight")
            }
        )
        if not idx:
            raise ValueError(f"no layers under {prefix!r} in the state dict")
        return cls(
            [state[f"{prefix}{i}.weight"] for i in idx],
            [state[f"{prefix}{i}.bias"] for i in idx],
            activation,
            output,
        )


class ObservationNormaliser:
    """``clip((obs - mean) / sqrt(var + eps), -clip, clip)`` with frozen statistics, in
    float32 into a preallocated buffer (the per-decision hot path).

    ``extra``: room left after the observation for features the caller appends (HDAO's
    subgoal and mode); the call returns the whole buffer, reused on the next call.
    """

    def __init__(
        self,
        mean: np.ndarray,
        var: np.ndarray,
        clip: float = 10.0,
        eps: float = 1e-8,
        extra: int = 0,
    ) -> None:
        self.mean = np.asarray(mean, np.float32)
        self.inv = (1.0 / np.sqrt(np.asarray(var, np.float64) + eps)).astype(np.float32)
        self.clip = float(clip)
        self.n = int(self.mean.shape[0])
        self.buf = np.zeros(self.n + extra, np.float32)
        self.clip32 = np.float32(self.clip)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        if HAVE_NUMBA:
            normalise_into(obs, self.mean, self.inv, self.clip32, self.buf)
            return self.buf
        v = self.buf[: self.n]
        np.subtract(obs, self.mean, out=v, casting="unsafe")
        np.multiply(v, self.inv, out=v)
        np.clip(v, -self.clip, self.clip, out=v)
        return self.buf
