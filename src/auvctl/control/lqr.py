"""LQR gains that are the same bits on every machine.

python-control's ``lqr`` and ``dlqr`` solve the Riccati equations with LAPACK, whose
OpenBLAS kernels are chosen per CPU (Haswell, SkylakeX, Zen, ...): the same code designs
gains that differ in the last bits from one machine to the next, and every episode flown
with them then differs too.  Here the two Riccati equations are solved with Python floats
only (IEEE-754 double, each operation correctly rounded, a fixed order of operations), so
the gains are bit-identical wherever Python runs.  ``tests/test_lqr.py`` checks them against
python-control to 1e-9 relative.

* :func:`care_gain` (continuous time): the matrix sign function of the Hamiltonian, Newton
  iteration with power-of-two determinant scaling (exact), then the stable invariant
  subspace by least squares (Byers 1987; Gardiner & Laub 1986).
* :func:`dare_gain` (discrete time): the structure-preserving doubling algorithm
  (Chu, Fan & Lin 2005), which needs no stabilising initial gain.

The systems are small (up to 12 states): each design takes milliseconds to a few hundred.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from auvctl.numerics import Mat, identity
from auvctl.numerics import solve as _solve


def _mat(a: np.ndarray | Sequence[Sequence[float]]) -> Mat:
    return [[float(v) for v in row] for row in np.atleast_2d(np.asarray(a, dtype=np.float64))]


_eye = identity


def _t(a: Mat) -> Mat:
    return [list(col) for col in zip(*a, strict=True)]


def _mm(a: Mat, b: Mat) -> Mat:
    bt = _t(b)
    out = []
    for row in a:
        out_row = []
        for col in bt:
            s = 0.0
            for x, y in zip(row, col, strict=True):
                s += x * y
            out_row.append(s)
        out.append(out_row)
    return out


def _add(a: Mat, b: Mat, sb: float = 1.0) -> Mat:
    return [[x + sb * y for x, y in zip(ra, rb, strict=True)] for ra, rb in zip(a, b, strict=True)]


def _scale(a: Mat, s: float) -> Mat:
    return [[s * x for x in row] for row in a]


def _norm1(a: Mat) -> float:
    return max(sum(abs(r[j]) for r in a) for j in range(len(a[0])))


def _inv(a: Mat) -> tuple[Mat, int]:
    return _solve(a, _eye(len(a)))


def _sym(a: Mat) -> Mat:
    return [[0.5 * (a[i][j] + a[j][i]) for j in range(len(a))] for i in range(len(a))]


def _sign(h: Mat, max_iter: int = 100, tol: float = 1e-14) -> Mat:
    """Matrix sign function by the scaled Newton iteration Z <- (cZ + (cZ)^-1) / 2, with
    c = 2^(-round(log2|det Z| / n)) (a power of two: scaling is exact; log2|det Z| is taken
    as e - 1/2 with 2^(e-1) <= |det Z| < 2^e, so c = 1 once det Z is near +-1)."""
    n = len(h)
    z = h
    for _ in range(max_iter):
        zi, e2 = _inv(z)
        k = -round((e2 - 0.5) / n)
        c = math.ldexp(1.0, k)
        z_new = _scale(_add(_scale(z, c), zi, 1.0 / c), 0.5)
        done = _norm1(_add(z_new, z, -1.0)) <= tol * _norm1(z_new)
        z = z_new
        if done:
            return z
    raise ArithmeticError("the matrix sign iteration did not converge")


def care(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The stabilising solution X of A'X + XA - XBR^-1B'X + Q = 0."""
    am, bm, qm, rm = _mat(a), _mat(b), _mat(q), _mat(r)
    n = len(am)
    rinv_bt, _ = _solve(rm, _t(bm))
    g = _mm(bm, rinv_bt)
    at = _t(am)
    ham = [am[i] + [-v for v in g[i]] for i in range(n)]
    ham += [[-v for v in qm[i]] + [-v for v in at[i]] for i in range(n)]
    s = _sign(ham)
    eye = _eye(n)
    # (S + I) [I; X] = 0: [S12; S22 + I] X = -[S11 + I; S21], least squares
    lhs = [s[i][n:] for i in range(n)] + _add([s[n + i][n:] for i in range(n)], eye)
    rhs = _add([s[i][:n] for i in range(n)], eye) + [s[n + i][:n] for i in range(n)]
    lt = _t(lhs)
    x, _ = _solve(_mm(lt, lhs), _scale(_mm(lt, rhs), -1.0))
    return np.array(_sym(x))


def care_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Continuous-time LQR gain K (u = -K x), as ``control.lqr`` returns it."""
    x = _mat(care(a, b, q, r))
    k, _ = _solve(_mat(r), _mm(_t(_mat(b)), x))
    return np.array(k)


def dare(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, max_iter: int = 100
) -> np.ndarray:
    """The stabilising solution X of X = A'XA - A'XB(R + B'XB)^-1 B'XA + Q (doubling)."""
    am, bm, rm = _mat(a), _mat(b), _mat(r)
    n = len(am)
    rinv_bt, _ = _solve(rm, _t(bm))
    g, h = _mm(bm, rinv_bt), _mat(q)
    eye = _eye(n)
    for _ in range(max_iter):
        w = _add(eye, _mm(g, h))  # I + G H
        w_a, _ = _solve(w, am)  # W^-1 A
        w_ga, _ = _solve(w, _mm(g, _t(am)))  # W^-1 G A'
        at = _t(am)
        h_new = _sym(_add(h, _mm(_mm(at, h), w_a)))
        g = _sym(_add(g, _mm(am, w_ga)))
        am = _mm(am, w_a)
        done = _norm1(_add(h_new, h, -1.0)) <= 1e-14 * _norm1(h_new)
        h = h_new
        if done:
            return np.array(h)
    raise ArithmeticError("the doubling iteration for the discrete Riccati equation diverged")


def dare_gain(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Discrete-time LQR gain K (u = -K x), as ``control.dlqr`` returns it."""
    am, bm, x = _mat(a), _mat(b), _mat(dare(a, b, q, r))
    bt_x = _mm(_t(bm), x)
    k, _ = _solve(_add(_mat(r), _mm(bt_x, bm)), _mm(bt_x, am))
    return np.array(k)
