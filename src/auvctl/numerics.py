"""Arithmetic whose result does not depend on the CPU: the few numpy forms that do, replaced.

Three things in numpy pick their kernels by the CPU they run on, and then round
differently (measured on one Intel Xeon with AVX-512 by changing the dispatch with
``NPY_DISABLE_CPU_FEATURES`` and ``OPENBLAS_CORETYPE``; docs/evaluation.md):

* BLAS: ``np.dot``, ``@`` and ``np.linalg.norm`` of a vector call OpenBLAS, whose kernels
  (Prescott, Haswell, SkylakeX, Zen, ...) sum in other orders and fuse multiply-adds
  differently, even for 3-vectors.
* float64 ``exp``, ``log``, ``power``, ``arctan2``, ``arctan``, ``tan``, ``arcsin`` and
  ``arccos`` take AVX-512 (SVML-derived) paths where the CPU has AVX-512; ``tanh`` takes an
  AVX2 path.  ``sin``, ``cos``, ``sqrt``, ``hypot`` and elementwise arithmetic did not change.
* LAPACK (Riccati solvers): :mod:`auvctl.control.lqr` has its own.

What feeds an episode uses the functions below instead: sums in a fixed order of exactly
rounded operations, and glibc's scalar ``libm`` (one implementation per instruction-set
level, the same on every x86-64-v3 CPU, Intel or AMD).  The numba kernels need none of
this: numba compiles without fast-math, so LLVM neither reorders sums nor fuses them.
"""

from __future__ import annotations

import math

import numpy as np


def dot(a: np.ndarray, b: np.ndarray) -> float:
    """a . b of two 1-D float vectors, summed left to right."""
    s = 0.0
    for x, y in zip(np.asarray(a, np.float64).tolist(), np.asarray(b, np.float64).tolist(),
                    strict=True):  # fmt: skip
        s += x * y
    return s


def norm(v: np.ndarray) -> float:
    """Euclidean length of a 1-D vector (CPython's ``math.hypot``: platform-independent)."""
    return math.hypot(*np.asarray(v, np.float64).ravel().tolist())


def matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """M v (float64) with each row summed by numpy's reduction (fixed order, no BLAS)."""
    return np.add.reduce(np.asarray(m, np.float64) * np.asarray(v, np.float64), axis=-1)


def _libm(fn):  # type: ignore[no-untyped-def]
    vec = np.vectorize(fn, otypes=[np.float64])

    def apply(x: np.ndarray | float) -> np.ndarray:
        return vec(np.asarray(x, np.float64))  # type: ignore[no-any-return]

    apply.__doc__ = f"Elementwise ``math.{fn.__name__}`` (glibc's libm) of a float64 array."
    return apply


exp = _libm(math.exp)
tanh = _libm(math.tanh)


Mat = list[list[float]]


def identity(n: int) -> Mat:
    return [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]


def solve(a: Mat, b: Mat) -> tuple[Mat, int]:
    """X with A X = B (Gauss-Jordan, partial pivoting) and e with 2^(e-1) <= |det A| < 2^e
    (exact: the pivots' mantissas are multiplied and renormalised, exponents summed)."""
    n, m = len(a), len(b[0])
    aug = [list(ra) + list(rb) for ra, rb in zip(a, b, strict=True)]
    mant, exp2 = 1.0, 0
    for k in range(n):
        p = max(range(k, n), key=lambda i: abs(aug[i][k]))
        if aug[p][k] == 0.0:
            raise ArithmeticError("singular matrix")
        aug[k], aug[p] = aug[p], aug[k]
        piv = aug[k][k]
        pm, pe = math.frexp(abs(piv))
        mant, me = math.frexp(mant * pm)
        exp2 += pe + me
        row_k = [v / piv for v in aug[k]]
        aug[k] = row_k
        for i in range(n):
            if i != k and aug[i][k] != 0.0:
                f = aug[i][k]
                aug[i] = [v - f * w for v, w in zip(aug[i], row_k, strict=True)]
    return [row[n : n + m] for row in aug], exp2
