"""Fast inference of trained MLP policies with numpy (no torch needed at run time).

A learned controller's decision is a few small matrix products; torch's per-call overhead
(50-70 us eager, 170-330 us through SB3's ``predict``, measured here) dwarfs them.  The
weights are read from a safe checkpoint (:mod:`auvctl.training.checkpoint`) into float32
numpy arrays and evaluated directly (`auvctl bench train` prints the decision times).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

ACTIVATIONS = {
    "relu": lambda x: np.maximum(x, 0.0),
    "tanh": np.tanh,
    "identity": lambda x: x,
}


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

    @property
    def in_features(self) -> int:
        return int(self._wt[0].shape[0])

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """Outputs for one input (n_in,) or a batch (B, n_in); a single input reuses
        preallocated buffers (the per-decision hot path)."""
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

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        v = self.buf[: self.n]
        np.subtract(obs, self.mean, out=v, casting="unsafe")
        np.multiply(v, self.inv, out=v)
        np.clip(v, -self.clip, self.clip, out=v)
        return self.buf
