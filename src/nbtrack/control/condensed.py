"""A condensed persistent LP (issue 19): the states of a MILP without binaries eliminated through
its dynamics, the usual move in embedded MPC.

The transcription (:func:`~nbtrack.control.cftoc.transcribe`) keeps every predicted state
``x^1..x^N`` as a column, tied to the inputs by the equality rows of (1b). Those rows are square
and invertible in ``x^1..x^N``, so every state is an affine function of the initial state and the
other columns ``y`` (inputs, distances, epigraph variables)::

    X = S0 x^0 + Sy y                                                   (1b), solved for X

Substituted into the inequality rows, the state bounds (the work area) and the cost, the problem
is an LP in ``y`` alone whose *row bounds* move with ``x^0`` (``K x^0``); per solve only those
bounds change and HiGHS re-runs from the previous basis. The feasible set in ``y`` and the cost
are those of the original LP, so the optimum is the same, and the solution is returned as the
original model's full column vector (states rebuilt from ``y``). Infinite state bounds make no
rows; a row without a coefficient in ``y`` (a fact about ``x^0`` alone) is checked on the host.

Measured lever, not used by the controller (docs/control.md, "The floor and the levers";
``benchmarks/bench_floor.py --levers``): on a mission's alone steps it was 1.37x slower than the
uncondensed LP, and its plans differed from the uncondensed LP's in 29 of 8,257 steps once
quantised (the tie-break makes the optimum unique only up to the solver's tolerances).
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from .cftoc import MILPArrays
from .highs import _f64, _i32, new_highs, run_within, STATUS
from .result import SolveResult

_ZERO = 1e-13  # |coefficient| below this is round-off of the elimination


class CondensedLP:
    """A persistent HiGHS LP of ``milp`` (no integer columns) with its states eliminated.

    The interface of :class:`~nbtrack.control.highs.HighsSolver`: :meth:`solve` with the initial
    state ``x0`` returns a :class:`SolveResult` whose ``x`` is in ``milp``'s column order.
    """

    def __init__(self, milp: MILPArrays, time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7):
        if milp.n_binaries:
            raise ValueError("CondensedLP takes an LP (no integer columns)")
        self.milp, self.time_limit_s = milp, float(time_limit_s)
        m = milp
        n = m.n_cols
        xc = m.x_cols
        x0c, x1c = xc[0], xc[1:].ravel()
        is_x = np.zeros(n, dtype=bool)
        is_x[xc.ravel()] = True
        yc = np.flatnonzero(~is_x)
        A = sp.csr_array(m.A)
        dyn = np.asarray(m.row_groups["dynamics"])
        other = np.setdiff1d(np.arange(m.n_rows), dyn)
        D = A[dyn]
        Dx1 = D[:, x1c].toarray()
        if Dx1.shape[0] != Dx1.shape[1] or not np.all(m.row_lb[dyn] == m.row_ub[dyn]):
            raise ValueError("the dynamics rows must be equalities square in x^1..x^N")
        # X1 = -Dx1^{-1} (Dx0 x0 + Dy y - rhs); rhs = 0 for (1b)
        inv = np.linalg.inv(Dx1)
        S0 = np.zeros((n, len(x0c)))           # every column's dependence on x0 (x rows only)
        Sy = np.zeros((n, len(yc)))
        S0[x0c, np.arange(len(x0c))] = 1.0
        S0[x1c] = -inv @ D[:, x0c].toarray()
        Sy[x1c] = -inv @ D[:, yc].toarray()
        Sy[yc, np.arange(len(yc))] = 1.0
        if np.any(m.row_lb[dyn] != 0.0):
            raise ValueError("the dynamics rows must have a zero right-hand side")
        S0[np.abs(S0) < _ZERO] = 0.0
        Sy[np.abs(Sy) < _ZERO] = 0.0
        # the inequality rows, then the finite state bounds of x^1..x^N, as rows in y
        Ao = A[other]
        G = np.vstack([Ao @ Sy, Sy[x1c]])
        K = np.vstack([Ao @ S0, S0[x1c]])
        lb = np.concatenate([m.row_lb[other], m.col_lb[x1c]])
        ub = np.concatenate([m.row_ub[other], m.col_ub[x1c]])
        G[np.abs(G) < _ZERO] = 0.0
        K[np.abs(K) < _ZERO] = 0.0
        keep = np.any(G != 0.0, axis=1) & (np.isfinite(lb) | np.isfinite(ub))
        self._check = ~np.any(G != 0.0, axis=1) & (np.isfinite(lb) | np.isfinite(ub))
        self._check_K, self._check_lb, self._check_ub = K[self._check], lb[self._check], ub[self._check]
        G, K, lb, ub = G[keep], K[keep], lb[keep], ub[keep]
        self._moving = np.flatnonzero(np.any(K != 0.0, axis=1)).astype(np.int32)
        self._K = np.ascontiguousarray(K[self._moving])
        self._lb, self._ub = lb[self._moving], ub[self._moving]
        self._S0, self._Sy, self._yc = S0, Sy, yc
        cost_y = m.c @ Sy                      # c_x Sy + c_y (Sy is the identity on y)
        self._c0 = m.c @ S0                    # the cost's part in x0 (a constant per solve)
        Gc = sp.csc_array(G)
        self._h = h = new_highs(time_limit_s, mip_rel_gap)
        h.passModel(int(len(yc)), int(G.shape[0]), int(Gc.nnz), 1, 1, float(m.offset), _f64(cost_y),
                    _f64(m.col_lb[yc]), _f64(m.col_ub[yc]), _f64(lb), _f64(ub),
                    _i32(Gc.indptr[:-1]), _i32(Gc.indices), _f64(Gc.data),
                    _i32(np.zeros(len(yc), dtype=np.int32)))
        self.n_rows, self.n_cols = G.shape

    def solve(self, x0: np.ndarray) -> SolveResult:
        """Solve with the initial state ``x0``; the result's ``x`` in the original column order."""
        t0 = time.perf_counter()
        try:
            x0 = _f64(x0)
            if self._check.any():
                v = self._check_K @ x0
                if np.any(v < self._check_lb - 1e-9) or np.any(v > self._check_ub + 1e-9):
                    return SolveResult("infeasible", False, float("nan"), None, time.perf_counter() - t0)
            shift = self._K @ x0
            h = self._h
            h.changeRowsBounds(len(self._moving), self._moving, self._lb - shift, self._ub - shift)
            run_within(h, self.time_limit_s)
            status = STATUS.get(h.getModelStatus(), "error")
            if status != "optimal":
                return SolveResult(status, False, float("nan"), None, time.perf_counter() - t0)
            y = np.array(h.getSolution().col_value)
            x = self._S0 @ x0 + self._Sy @ y
            obj = float(h.getInfo().objective_function_value) + float(self._c0 @ x0)
            return SolveResult(status, True, obj, x, time.perf_counter() - t0)
        except Exception as exc:  # a solver fault must never crash the controller
            return SolveResult(f"error: {exc}", False, float("nan"), None, time.perf_counter() - t0)
