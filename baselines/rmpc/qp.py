"""The linear time-varying MPC quadratic program, built once, updated in place for OSQP.

Decision vector ``z = [x_0 .. x_N, u_0 .. u_{N-1}, s_obs (N x M), s_depth (N)]``.
Constraints (rows, in this order):

1. ``x_0 = x_now``
2. ``x_{k+1} - A_k x_k - B_k u_k = c_k``                      (dynamics, k = 0..N-1)
3. ``u_lo <= u_k <= u_hi``                                    (tightened input bounds)
4. ``du_lo <= u_k - u_{k-1} <= du_hi``                         (u_{-1} = the applied input)
5. ``n_jk . p_k + s_jk >= b_jk``                              (obstacle half-spaces, slack)
6. ``z_lo_k <= z_k + s_k``, ``z_k - s_k <= z_hi_k``             (depth band, slack)
7. ``lo <= x_k[i] <= hi`` for pitch, surge, sway, heave and the body rates
   (keeps the plan where the model's linearisation and its RK4 step stay valid)
8. ``s >= 0``

The sparsity pattern never changes: every entry that can ever be non-zero is stored
(``A_k`` and ``B_k`` as full blocks, obstacle normals as 3 entries per row), and
:meth:`LTVQP.update` rewrites only the data array through index maps recorded after
``sort_indices()`` (OSQP needs sorted CSC; skipping that gives "KKT not quasidefinite").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

NX, NU = 12, 3
#: bounded state components: theta, u, v, w, p, q, r
STATE_BOUNDED = (4, 6, 7, 8, 9, 10, 11)
_OK = ("solved", "solved inaccurate")


@dataclass(frozen=True)
class QPWeights:
    """Stage costs (SI units, rad) and slack penalties."""

    pos: float = 1.0  # per m^2
    depth: float = 2.0  # extra weight on z
    att: float = 2.0  # roll and pitch, per rad^2
    rates: float = 0.5  # p, q, r
    vel: float = 0.2  # v, w
    thrust: float = 0.02  # per N^2 deviation from trim
    fins: float = 2.0  # per rad^2
    d_thrust: float = 0.05  # rate penalties, per step^2
    d_fins: float = 60.0
    slack_l1: float = 2000.0
    slack_l2: float = 2000.0


class LTVQP:
    """Holds the OSQP problem and the index maps for in-place updates."""

    def __init__(self, n: int, m_obs: int, w: QPWeights, u_trim: np.ndarray) -> None:
        self.N, self.M, self.w = n, m_obs, w
        N, M = n, m_obs
        self.ix = lambda k: k * NX
        self.iu = lambda k: (N + 1) * NX + k * NU
        self.is_obs = lambda k, j: (N + 1) * NX + N * NU + k * M + j
        self.is_dep = lambda k: (N + 1) * NX + N * NU + N * M + k
        self.nz = (N + 1) * NX + N * NU + N * M + N
        self.n_slack = N * M + N
        self.u_trim = np.asarray(u_trim, dtype=float)
        self._build_cost()
        self._build_constraints()
        # pristine data for every setup: OSQP scales the problem from the data it is set up
        # with, so setting up from the last episode's data would carry that episode over
        self._setup_data = (self.q.copy(), self.A.copy(), self.l.copy(), self.u.copy())
        self.reset()

    def reset(self) -> None:
        """A fresh OSQP workspace: no warm start or adapted rho carried between episodes, so
        an episode's result does not depend on the episodes solved before it."""
        q, A, lo, hi = self._setup_data
        self.solver = osqp.OSQP()
        self.solver.setup(
            P=self.P,
            q=q.copy(),
            A=A.copy(),
            l=lo.copy(),
            u=hi.copy(),
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=1e-4,
            eps_rel=1e-4,
            max_iter=4000,
            check_termination=10,
            adaptive_rho=True,
        )

    # ------------------------------------------------------------------ cost
    def _build_cost(self) -> None:
        N, w = self.N, self.w
        diag = np.zeros(self.nz)
        sx = np.zeros(NX)
        sx[0:3] = w.pos
        sx[2] += w.depth
        sx[3:5] = w.att
        sx[7:9] = w.vel
        sx[9:12] = w.rates
        for k in range(1, N + 1):
            diag[self.ix(k) : self.ix(k) + NX] = sx
        su = np.array([w.thrust, w.fins, w.fins])
        sdu = np.array([w.d_thrust, w.d_fins, w.d_fins])
        rows, cols, vals = [], [], []
        for k in range(N):
            i = self.iu(k)
            diag[i : i + NU] += su
            # rate penalty: sdu (u_k - u_{k-1})^2 (u_{-1} enters the linear term)
            diag[i : i + NU] += sdu
            if k > 0:
                diag[i - NU : i] += sdu
                for c in range(NU):
                    rows += [i + c, i - NU + c]
                    cols += [i - NU + c, i + c]
                    vals += [-sdu[c], -sdu[c]]
        s0 = (self.N + 1) * NX + N * NU
        diag[s0:] = w.slack_l2
        P = sp.coo_matrix(
            (np.r_[diag, vals], (np.r_[np.arange(self.nz), rows], np.r_[np.arange(self.nz), cols])),
            shape=(self.nz, self.nz),
        )
        self.P = sp.triu(P.tocsc(), format="csc")
        self.P.sort_indices()
        self.diag_x = sx
        self.sdu = sdu
        self.su = su
        self.q = np.zeros(self.nz)

    # ----------------------------------------------------------- constraints
    def _build_constraints(self) -> None:
        N, M = self.N, self.M
        rows, cols = [], []
        r = 0
        self.r_init = r
        for i in range(NX):
            rows.append(r + i)
            cols.append(self.ix(0) + i)
        r += NX
        self.r_dyn = r
        for k in range(N):
            for i in range(NX):
                rows.append(r + i)
                cols.append(self.ix(k + 1) + i)  # +I
                for j in range(NX):
                    rows.append(r + i)
                    cols.append(self.ix(k) + j)  # -A_k
                for j in range(NU):
                    rows.append(r + i)
                    cols.append(self.iu(k) + j)  # -B_k
            r += NX
        self.r_u = r
        for k in range(N):
            for j in range(NU):
                rows.append(r)
                cols.append(self.iu(k) + j)
                r += 1
        self.r_du = r
        for k in range(N):
            for j in range(NU):
                rows.append(r)
                cols.append(self.iu(k) + j)
                if k > 0:
                    rows.append(r)
                    cols.append(self.iu(k - 1) + j)
                r += 1
        self.r_obs = r
        for k in range(N):
            for j in range(M):
                for a in range(3):
                    rows.append(r)
                    cols.append(self.ix(k + 1) + a)
                rows.append(r)
                cols.append(self.is_obs(k, j))
                r += 1
        self.r_dep = r
        for k in range(N):
            for _ in range(2):  # z + s >= lo, z - s <= hi
                rows.append(r)
                cols.append(self.ix(k + 1) + 2)
                rows.append(r)
                cols.append(self.is_dep(k))
                r += 1
        self.r_th = r
        for k in range(N):
            for i in STATE_BOUNDED:
                rows.append(r)
                cols.append(self.ix(k + 1) + i)
                r += 1
        self.r_s = r
        s0 = (N + 1) * NX + N * NU
        for i in range(self.n_slack):
            rows.append(r)
            cols.append(s0 + i)
            r += 1
        self.n_con = r
        rows_a, cols_a = np.array(rows), np.array(cols)
        # placeholder values: position in the COO list, to find each entry after sorting
        A = sp.csc_matrix(
            (np.arange(1, len(rows_a) + 1, dtype=float), (rows_a, cols_a)),
            shape=(self.n_con, self.nz),
        )
        A.sort_indices()
        order = A.data.astype(np.int64) - 1  # coo index stored at each CSC slot
        self.slot = np.empty(len(order), dtype=np.int64)
        self.slot[order] = np.arange(len(order))  # coo index -> CSC data index
        self.coo_rows, self.coo_cols = rows_a, cols_a
        self.values = np.zeros(len(rows_a))
        self._static_values()
        A.data = self.values[order].copy()
        self.A = A
        self.l = np.full(self.n_con, -np.inf)
        self.u = np.full(self.n_con, np.inf)
        self._coo_index = {}

    def _static_values(self) -> None:
        v = self.values
        idx = 0
        v[idx : idx + NX] = 1.0
        idx += NX
        self.dyn_start = idx
        idx += self.N * NX * (1 + NX + NU)
        v[idx : idx + self.N * NU] = 1.0
        idx += self.N * NU
        for k in range(self.N):
            for _ in range(NU):
                v[idx] = 1.0
                idx += 1
                if k > 0:
                    v[idx] = -1.0
                    idx += 1
        self.obs_start = idx
        for _ in range(self.N * self.M):
            v[idx : idx + 3] = 0.0
            v[idx + 3] = 1.0
            idx += 4
        for _ in range(self.N):
            v[idx], v[idx + 1] = 1.0, 1.0  # z + s >= lo
            v[idx + 2], v[idx + 3] = 1.0, -1.0  # z - s <= hi
            idx += 4
        nb = self.N * len(STATE_BOUNDED)
        v[idx : idx + nb] = 1.0
        idx += nb
        v[idx : idx + self.n_slack] = 1.0

    # --------------------------------------------------------------- update
    def update(
        self,
        x0: np.ndarray,
        A: np.ndarray,
        B: np.ndarray,
        c: np.ndarray,
        x_ref: np.ndarray,
        u_prev: np.ndarray,
        u_lo: np.ndarray,
        u_hi: np.ndarray,
        du_max: np.ndarray,
        normals: np.ndarray,
        bounds: np.ndarray,
        z_lo: np.ndarray,
        z_hi: np.ndarray,
        state_lo: np.ndarray,
        state_hi: np.ndarray,
    ) -> None:
        """New data for one solve.  Shapes: A (N, 12, 12), B (N, 12, 3), c (N, 12),
        x_ref (N+1, 12), normals (N, M, 3), bounds (N, M), z_lo/z_hi (N,)."""
        N, M = self.N, self.M
        v = self.values
        blk = np.concatenate([np.ones((N, NX, 1)), -A, -B], axis=2)  # (N, 12, 1+12+3)
        v[self.dyn_start : self.dyn_start + N * NX * (1 + NX + NU)] = blk.ravel()
        ob = np.concatenate([normals, np.ones((N, M, 1))], axis=2)
        v[self.obs_start : self.obs_start + N * M * 4] = ob.ravel()
        self.A.data[self.slot] = v
        lb, ub = self.l, self.u
        lb[:NX] = ub[:NX] = x0
        lb[self.r_dyn : self.r_u] = ub[self.r_dyn : self.r_u] = c.ravel()
        lb[self.r_u : self.r_du] = np.tile(u_lo, N)
        ub[self.r_u : self.r_du] = np.tile(u_hi, N)
        du_lo = np.tile(-du_max, N)
        du_hi = np.tile(du_max, N)
        du_lo[:NU] += u_prev
        du_hi[:NU] += u_prev
        lb[self.r_du : self.r_obs], ub[self.r_du : self.r_obs] = du_lo, du_hi
        active = np.isfinite(bounds)
        lb[self.r_obs : self.r_dep] = np.where(active, bounds, -np.inf).ravel()
        ub[self.r_obs : self.r_dep] = np.inf
        lo_rows = np.empty(2 * N)
        hi_rows = np.empty(2 * N)
        lo_rows[0::2], hi_rows[0::2] = z_lo, np.inf
        lo_rows[1::2], hi_rows[1::2] = -np.inf, z_hi
        lb[self.r_dep : self.r_th], ub[self.r_dep : self.r_th] = lo_rows, hi_rows
        lb[self.r_th : self.r_s] = np.tile(state_lo, N)
        ub[self.r_th : self.r_s] = np.tile(state_hi, N)
        lb[self.r_s :], ub[self.r_s :] = 0.0, np.inf
        # linear cost: -Q x_ref, -R u_trim, rate term of u_{-1}, slack l1
        q = self.q
        q[:] = 0.0
        for k in range(1, N + 1):
            q[self.ix(k) : self.ix(k) + NX] = -self.diag_x * x_ref[k]
        for k in range(N):
            i = self.iu(k)
            q[i : i + NU] = -self.su * self.u_trim
        q[self.iu(0) : self.iu(0) + NU] += -self.sdu * u_prev
        q[(N + 1) * NX + N * NU :] = self.w.slack_l1
        self.solver.update(q=q, l=lb, u=ub, Ax=self.A.data)

    def solve(self) -> tuple[bool, np.ndarray, np.ndarray, np.ndarray, int]:
        """(ok, X (N+1, 12), U (N, 3), slacks, iterations)."""
        res = self.solver.solve(raise_error=False)
        ok = res.info.status in _OK
        z = res.x if res.x is not None else np.full(self.nz, np.nan)
        ok = ok and bool(np.all(np.isfinite(z)))
        N = self.N
        X = z[: (N + 1) * NX].reshape(N + 1, NX)
        U = z[(N + 1) * NX : (N + 1) * NX + N * NU].reshape(N, NU)
        S = z[(N + 1) * NX + N * NU :]
        return ok, X, U, S, int(res.info.iter)
