"""Numeric simulator: steps one or N REMUS 100 vehicles with the model's own expressions.

The step is the model's ``sim_step`` CasADi Function (actuator saturation and fin
slew-rate limit, then RK4), compiled to C through :mod:`auvctl.sim.codegen` and
called through ctypes.  Where no C compiler exists (or ``backend="casadi"``), the
same Function is evaluated by CasADi's virtual machine: slower, identical results
up to rounding.

Numerical failure never raises: each vehicle carries a status code
(:data:`~auvctl.sim.codegen.STATUS_TEXT`), and a failed vehicle keeps its last
healthy state and stops moving until it is reset.
"""

from __future__ import annotations

import ctypes
import logging
import os
from dataclasses import dataclass

import casadi as ca
import numpy as np

from auvctl.model.mismatch import plant_vector
from auvctl.model.remus100 import NU, NX, AUVModel
from auvctl.sim.codegen import (
    STATUS_ATTITUDE,
    STATUS_BAD_INPUT,
    STATUS_NONFINITE,
    STATUS_OK,
    STATUS_RUNAWAY,
    BatchArgs,
    CompileError,
    compile_library,
    load_batch_function,
)

log = logging.getLogger(__name__)
_WARNED: set[str] = set()  # fallback reasons already reported in this process


@dataclass(frozen=True)
class HealthBounds:
    """State bounds beyond which a vehicle is declared failed (SI units)."""

    speed_max: float = 10.0  # m/s, |[u, v, w]|; REMUS 100 tops out near 2.5 m/s
    rate_max: float = 10.0  # rad/s, max(|p|, |q|, |r|)
    theta_max: float = np.deg2rad(85.0)  # rad, |pitch|: Euler angles are singular at 90 deg


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


class BatchStepper:
    """Stateless batched step: ``(x, u_cmd, u_prev, v_c, dt) -> (x_next, u_applied, status)``.

    Arrays are C-contiguous float64: x (N, 12), u_cmd and u_prev (N, 3), v_c (N, W) or
    (W,), W = 3 (the current) or, with ``plant=True``, 3 + the plant vector's length
    (:mod:`auvctl.model.mismatch`).
    """

    def __init__(
        self,
        model: AUVModel,
        backend: str = "auto",
        bounds: HealthBounds | None = None,
        plant: bool = False,
    ) -> None:
        if backend not in ("auto", "c", "casadi"):
            raise ValueError(f"backend must be auto, c or casadi, got {backend!r}")
        self.model = model
        # the nominal step, or the perturbed plant's (its "current" carries the plant vector)
        self.fn = model.plant_sim_step if plant else model.sim_step
        self.nvc = self.fn.size1_in(3)
        self.bounds = bounds or HealthBounds()
        self._c = None
        self.codegen_variant: str | None = None
        if backend == "auto" and os.environ.get("AUVCTL_CODEGEN") == "off":
            backend = "casadi"
        if backend in ("auto", "c"):
            try:
                lib, self.codegen_variant = compile_library(self.fn)
                self._c, self._run = load_batch_function(lib)
            except (CompileError, OSError) as exc:
                if backend == "c":
                    raise
                if str(exc) not in _WARNED:  # once per process and reason
                    _WARNED.add(str(exc))
                    log.warning(
                        "auvctl: C code generation unavailable (%s); "
                        "falling back to CasADi evaluation (slower)",
                        exc,
                    )
        self.backend = "c" if self._c is not None else "casadi"
        self._maps: dict[int, ca.Function] = {}

    def __call__(
        self,
        x: np.ndarray,
        u_cmd: np.ndarray,
        u_prev: np.ndarray,
        v_c: np.ndarray,
        dt: float,
        out: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.ascontiguousarray(x, dtype=np.float64).reshape(-1, NX)
        n = x.shape[0]
        u_cmd = np.ascontiguousarray(u_cmd, dtype=np.float64).reshape(n, NU)
        u_prev = np.ascontiguousarray(u_prev, dtype=np.float64).reshape(n, NU)
        v_c = np.ascontiguousarray(v_c, dtype=np.float64)
        if v_c.shape not in ((self.nvc,), (n, self.nvc)):
            raise ValueError(
                f"v_c must have shape ({self.nvc},) or ({n}, {self.nvc}), got {v_c.shape}"
            )
        if v_c.shape == (self.nvc,):
            stride = 0
        else:
            v_c = v_c.reshape(n, self.nvc)
            stride = self.nvc
        if out is None:
            out = (np.empty((n, NX)), np.empty((n, NU)), np.empty(n, dtype=np.int32))
        xo, uo, st = out
        if self._c is not None:
            b = self.bounds
            self._c(
                n,
                _ptr(x),
                _ptr(u_cmd),
                _ptr(u_prev),
                _ptr(v_c),
                stride,
                float(dt),
                _ptr(xo),
                _ptr(uo),
                _ptr(st),
                b.speed_max,
                b.rate_max,
                b.theta_max,
            )
        else:
            self._casadi_step(x, u_cmd, u_prev, v_c, stride, dt, xo, uo, st)
        return xo, uo, st

    def _casadi_step(self, x, u_cmd, u_prev, v_c, stride, dt, xo, uo, st) -> None:
        n = x.shape[0]
        fn = self._maps.get(n)
        if fn is None:
            fn = self.fn.map(n) if n > 1 else self.fn
            self._maps[n] = fn
        vc = np.broadcast_to(v_c, (n, self.nvc)) if stride == 0 else v_c
        xn, un = fn(x.T, u_cmd.T, u_prev.T, vc.T, dt)
        xo[:] = np.asarray(xn).T.reshape(n, NX)
        uo[:] = np.asarray(un).T.reshape(n, NU)
        b = self.bounds
        finite = np.isfinite(xo).all(axis=1)
        with np.errstate(invalid="ignore"):
            speed = np.linalg.norm(xo[:, 6:9], axis=1)
            rate = np.abs(xo[:, 9:12]).max(axis=1)
            st[:] = STATUS_OK
            st[(speed > b.speed_max) | (rate > b.rate_max)] = STATUS_RUNAWAY
            st[(st == STATUS_OK) & (np.abs(xo[:, 4]) > b.theta_max)] = STATUS_ATTITUDE
        st[~finite] = STATUS_NONFINITE
        vc3 = np.broadcast_to(v_c, (n, self.nvc))[:, :3]
        bad_in = ~np.isfinite(u_cmd).all(axis=1) | ~np.isfinite(vc3).all(axis=1)
        st[bad_in] = STATUS_BAD_INPUT


class Simulator:
    """Holds the state of N vehicles and steps them with a fixed ``dt`` (s).

    ``x`` (N, 12) is the state ``[x, y, z, phi, theta, psi, u, v, w, p, q, r]`` (NED, body);
    ``u`` (N, 3) the input actually applied at the last step (after saturation and slew
    limit); ``status`` (N,) the health code of each vehicle.  ``step`` returns views of the
    internal buffers: copy them if you keep them past the next step.
    """

    def __init__(
        self,
        model: AUVModel | None = None,
        n: int = 1,
        dt: float = 0.1,
        backend: str = "auto",
        bounds: HealthBounds | None = None,
        plant: bool = False,
    ) -> None:
        if n < 1:
            raise ValueError("n must be >= 1")
        if not dt > 0:
            raise ValueError("dt must be positive (s)")
        self.model = model or AUVModel()
        self.n, self.dt = n, float(dt)
        self.stepper = BatchStepper(self.model, backend=backend, bounds=bounds, plant=plant)
        self._x = [np.zeros((n, NX)), np.zeros((n, NX))]
        self._u = [np.zeros((n, NU)), np.zeros((n, NU))]
        self._ucmd = np.zeros((n, NU))
        # the current (N, 3), and with a perturbed plant each vehicle's plant vector after it
        self._vc = np.zeros((n, self.stepper.nvc))
        if plant:
            self._vc[:, 3:] = plant_vector(self.model.params, {})
        self._status = np.zeros(n, dtype=np.int32)
        self._scratch = np.zeros(n, dtype=np.int32)
        self._cur = 0
        self._vc_zero = True
        self.t = 0.0
        self._any_failed = False
        self._fast = None
        if self.stepper._c is not None:  # prebuilt argument structs: the fast path
            b = self.stepper.bounds
            structs = []
            for cur in (0, 1):
                nxt = 1 - cur
                structs.append(
                    ctypes.byref(
                        BatchArgs(
                            n,
                            _ptr(self._x[cur]),
                            _ptr(self._ucmd),
                            _ptr(self._u[cur]),
                            _ptr(self._vc),
                            self.stepper.nvc,
                            self.dt,
                            _ptr(self._x[nxt]),
                            _ptr(self._u[nxt]),
                            _ptr(self._scratch),
                            b.speed_max,
                            b.rate_max,
                            b.theta_max,
                        )
                    )
                )
            self._fast = (self.stepper._run, structs)

    @property
    def plant(self) -> np.ndarray | None:
        """Each vehicle's plant vector (N, P; :mod:`auvctl.model.mismatch`), or None for
        the nominal model.  Write a row to give that vehicle another plant."""
        return self._vc[:, 3:] if self.stepper.nvc > 3 else None

    @property
    def backend(self) -> str:
        """``"c"`` (compiled) or ``"casadi"`` (CasADi virtual machine)."""
        return self.stepper.backend

    @property
    def build(self) -> str:
        """Which build steps the vehicles: ``"simd"`` or ``"scalar"`` (compiled C) or
        ``"casadi"`` (the interpreter); results of two builds differ in the last digits."""
        if self.stepper.backend == "c":
            return str(self.stepper.codegen_variant)
        return "casadi"

    @property
    def x(self) -> np.ndarray:
        return self._x[self._cur]

    @property
    def u(self) -> np.ndarray:
        return self._u[self._cur]

    @property
    def status(self) -> np.ndarray:
        return self._status

    def reset(
        self, x0: np.ndarray, u0: np.ndarray | None = None, mask: np.ndarray | None = None
    ) -> None:
        """Set the state (and previously applied input) of all vehicles, or those in ``mask``."""
        x0 = np.asarray(x0, dtype=np.float64)
        u0 = np.zeros(NU) if u0 is None else np.asarray(u0, dtype=np.float64)
        sel = slice(None) if mask is None else np.asarray(mask)
        self.x[sel] = x0
        self.u[sel] = u0
        self._status[sel] = STATUS_OK
        self._any_failed = bool(self._status.any())
        if mask is None:
            self.t = 0.0

    def step(
        self, u_cmd: np.ndarray, v_c: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance every vehicle by ``dt`` with commands u_cmd (N, 3) [N, rad, rad] and
        currents v_c (N, 3) or (3,) in NED (m/s).  Returns ``(x, status)``."""
        self._ucmd[:] = u_cmd
        vc = self._vc if self.stepper.nvc == 3 else self._vc[:, :3]
        if v_c is not None:
            vc[:] = v_c
            self._vc_zero = False
        elif not self._vc_zero:
            vc[:] = 0.0
            self._vc_zero = True
        cur, nxt = self._cur, 1 - self._cur
        if self._fast is not None:
            run, structs = self._fast
            nfail = run(structs[cur])
        else:
            self.stepper(
                self._x[cur],
                self._ucmd,
                self._u[cur],
                self._vc,
                self.dt,
                out=(self._x[nxt], self._u[nxt], self._scratch),
            )
            nfail = int(np.count_nonzero(self._scratch))
        if nfail or self._any_failed:
            self._merge_failures(cur, nxt)
        self._cur = nxt
        self.t += self.dt
        return self._x[nxt], self._status

    def _merge_failures(self, cur: int, nxt: int) -> None:
        # a vehicle that failed (now or earlier) keeps its last healthy state
        new = (self._scratch != STATUS_OK) & (self._status == STATUS_OK)
        self._status[new] = self._scratch[new]
        bad = self._status != STATUS_OK
        self._any_failed = bool(bad.any())
        self._x[nxt][bad] = self._x[cur][bad]
        self._u[nxt][bad] = self._u[cur][bad]


__all__ = [
    "STATUS_ATTITUDE",
    "STATUS_BAD_INPUT",
    "STATUS_NONFINITE",
    "STATUS_OK",
    "STATUS_RUNAWAY",
    "BatchStepper",
    "HealthBounds",
    "Simulator",
]
