"""The constrained finite-time optimal control problem (eq. 1a) of an MLD system as a MILP.

    min  |P x^N| + sum_{k<N} |Q1 u^k| + |Q2 delta^k| + |Q3 z^k| + |Q4 x^k|     (1a)
    s.t. (1b) and (1d) for k = 0..N-1, x^0 given, optional column bounds.

Every ``|.|`` is a weighted 1-norm. A term whose rows each pick one variable with a
positive weight and whose variable is bounded below by 0 is linear as it stands; any other
term gets epigraph variables ``t >= +-(Q w)``. The MILP is sparse and built once: per
solve only the column bounds of ``x^0`` change (:meth:`MILPArrays.bounds_for`).
Variables are ordered ``x^0..x^N, u^0..u^{N-1}, delta^0.., z^0.., t``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .mld import MLDSystem

INF = np.inf


@dataclass(frozen=True)
class CFTOC:
    """Horizon, 1-norm weights and bounds of problem (1).

    Bounds (``x_lb``... arrays of the block's size, None = free; ``z`` and the continuous
    part of ``u`` may be bounded too) apply at every step; ``x`` bounds apply to
    ``x^1..x^N`` only, since ``x^0`` is fixed per solve.
    """

    mld: MLDSystem
    N: int
    P: object = None
    Q1: object = None
    Q2: object = None
    Q3: object = None
    Q4: object = None
    x_lb: np.ndarray | None = None
    x_ub: np.ndarray | None = None
    u_lb: np.ndarray | None = None
    u_ub: np.ndarray | None = None
    z_lb: np.ndarray | None = None
    z_ub: np.ndarray | None = None


@dataclass(frozen=True)
class MILPArrays:
    """``min c'v + offset  s.t. row_lb <= A v <= row_ub, col_lb <= v <= col_ub``.

    ``integrality`` is 1 for integer (binary) columns. ``x_cols`` (N+1, nx), ``u_cols``
    (N, nu), ``d_cols`` (N, nd) and ``z_cols`` (N, nz) give each variable's column;
    ``row_groups`` maps a name to the row indices of that kind (for size reports).
    """

    c: np.ndarray
    A: sp.csc_array
    row_lb: np.ndarray
    row_ub: np.ndarray
    col_lb: np.ndarray
    col_ub: np.ndarray
    integrality: np.ndarray
    x_cols: np.ndarray
    u_cols: np.ndarray
    d_cols: np.ndarray
    z_cols: np.ndarray
    offset: float = 0.0
    row_groups: dict = field(default_factory=dict)

    @property
    def n_cols(self) -> int:
        """Number of variables."""
        return self.c.shape[0]

    @property
    def n_rows(self) -> int:
        """Number of constraint rows."""
        return self.row_lb.shape[0]

    @property
    def n_binaries(self) -> int:
        """Number of integer columns (all binary here)."""
        return int(np.count_nonzero(self.integrality))

    def bounds_for(self, x0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Column bounds with ``x^0`` fixed to ``x0`` (copies; the arrays are not changed)."""
        lb, ub = self.col_lb.copy(), self.col_ub.copy()
        lb[self.x_cols[0]] = x0
        ub[self.x_cols[0]] = x0
        return lb, ub

    def objective(self, v: np.ndarray) -> float:
        """Objective value of a full column vector ``v``."""
        return float(self.c @ v + self.offset)


class _Blocks:
    """Accumulates sparse blocks at (row, column) offsets as COO triplets."""

    def __init__(self) -> None:
        self.r: list[np.ndarray] = []
        self.c: list[np.ndarray] = []
        self.v: list[np.ndarray] = []

    def add(self, m, row0: int, col0: int, sign: float = 1.0) -> None:
        """Add ``sign * m`` with its top-left corner at (row0, col0)."""
        m = sp.coo_array(m)
        if m.nnz:
            self.r.append(m.row + row0)
            self.c.append(m.col + col0)
            self.v.append(sign * m.data)

    def add_cols(self, m, row0: int, cols: np.ndarray, sign: float = 1.0) -> None:
        """Add ``sign * m`` with row offset ``row0`` and its columns mapped to ``cols``."""
        m = sp.coo_array(m)
        if m.nnz:
            self.r.append(m.row + row0)
            self.c.append(np.asarray(cols)[m.col])
            self.v.append(sign * m.data)

    def matrix(self, nrows: int, ncols: int) -> sp.csc_array:
        """The accumulated matrix in CSC form (duplicates summed)."""
        if not self.r:
            return sp.csc_array((nrows, ncols))
        coo = sp.coo_array((np.concatenate(self.v), (np.concatenate(self.r),
                            np.concatenate(self.c))), shape=(nrows, ncols))
        return sp.csc_array(coo)


def _is_direct(Q: sp.csr_array, lb: np.ndarray) -> bool:
    """True when ``|Q w|`` equals ``Q w`` for every feasible ``w`` (one positive entry per row, w >= 0)."""
    Q = sp.csr_array(Q)
    if Q.nnz == 0:
        return True
    per_row = np.diff(Q.indptr)
    if np.any(per_row > 1) or np.any(Q.data < 0):
        return False
    return bool(np.all(lb[Q.indices] >= 0))


def _block_bounds(n: int, lb, ub) -> tuple[np.ndarray, np.ndarray]:
    lo = np.full(n, -INF) if lb is None else np.asarray(lb, dtype=float).copy()
    hi = np.full(n, INF) if ub is None else np.asarray(ub, dtype=float).copy()
    return lo, hi


def transcribe(prob: CFTOC) -> MILPArrays:
    """Transcribe problem (1) into :class:`MILPArrays` (sparse, non-condensed)."""
    m, N = prob.mld, prob.N
    nx, nu, nd, nz, nr = m.nx, m.nu, m.nd, m.nz, m.nrows
    x_cols = np.arange((N + 1) * nx).reshape(N + 1, nx)
    off = (N + 1) * nx
    u_cols = off + np.arange(N * nu).reshape(N, nu)
    off += N * nu
    d_cols = off + np.arange(N * nd).reshape(N, nd)
    off += N * nd
    z_cols = off + np.arange(N * nz).reshape(N, nz)
    nv = off + N * nz

    col_lb, col_ub = np.full(nv, -INF), np.full(nv, INF)
    integ = np.zeros(nv, dtype=np.int32)
    xl, xu = _block_bounds(nx, prob.x_lb, prob.x_ub)
    ul, uu = _block_bounds(nu, prob.u_lb, prob.u_ub)
    zl, zu = _block_bounds(nz, prob.z_lb, prob.z_ub)
    for k in range(N):
        col_lb[x_cols[k + 1]], col_ub[x_cols[k + 1]] = xl, xu
        col_lb[u_cols[k]], col_ub[u_cols[k]] = ul, uu
        col_lb[d_cols[k]], col_ub[d_cols[k]] = 0.0, 1.0
        col_lb[z_cols[k]], col_ub[z_cols[k]] = zl, zu
        integ[d_cols[k]] = 1
        if m.n_ub:
            bu = u_cols[k, nu - m.n_ub:]
            integ[bu] = 1
            col_lb[bu], col_ub[bu] = np.maximum(col_lb[bu], 0), np.minimum(col_ub[bu], 1)
    if m.n_xb:
        bx = x_cols[1:, nx - m.n_xb:].ravel()
        integ[bx] = 1
        col_lb[bx], col_ub[bx] = np.maximum(col_lb[bx], 0), np.minimum(col_ub[bx], 1)

    blocks = _Blocks()
    row_lb: list[np.ndarray] = []
    row_ub: list[np.ndarray] = []
    groups: dict[str, list[int]] = {}
    nrow = 0
    eye = sp.eye_array(nx, format="csr")
    # (1b) dynamics: x^{k+1} - A x^k - B1 u^k - B2 d^k - B3 z^k = 0
    for k in range(N):
        blocks.add_cols(eye, nrow, x_cols[k + 1])
        blocks.add_cols(m.A, nrow, x_cols[k], -1.0)
        blocks.add_cols(m.B1, nrow, u_cols[k], -1.0)
        blocks.add_cols(m.B2, nrow, d_cols[k], -1.0)
        blocks.add_cols(m.B3, nrow, z_cols[k], -1.0)
        row_lb.append(np.zeros(nx))
        row_ub.append(np.zeros(nx))
        groups.setdefault("dynamics", []).extend(range(nrow, nrow + nx))
        nrow += nx
    # (1d): E2 d + E3 z - E1 u - E4 x <= E5
    labels = np.asarray(m.row_labels) if nr else np.zeros(0, dtype=str)
    for k in range(N):
        blocks.add_cols(m.E2, nrow, d_cols[k])
        blocks.add_cols(m.E3, nrow, z_cols[k])
        blocks.add_cols(m.E1, nrow, u_cols[k], -1.0)
        blocks.add_cols(m.E4, nrow, x_cols[k], -1.0)
        row_lb.append(np.full(nr, -INF))
        row_ub.append(m.E5.astype(float))
        for i, lab in enumerate(labels):
            groups.setdefault(str(lab), []).append(nrow + i)
        nrow += nr

    # (1a) objective
    c = np.zeros(nv)
    terms = [(prob.Q1, u_cols[k]) for k in range(N)] + [(prob.Q2, d_cols[k]) for k in range(N)]
    terms += [(prob.Q3, z_cols[k]) for k in range(N)] + [(prob.Q4, x_cols[k]) for k in range(N)]
    terms += [(prob.P, x_cols[N])]
    n_t = 0
    epi: list[tuple[sp.csr_array, np.ndarray]] = []
    for Q, cols in terms:
        if Q is None:
            continue
        Q = sp.csr_array(Q)
        if Q.nnz == 0:
            continue
        if _is_direct(Q, col_lb[cols]):
            np.add.at(c, cols[Q.indices], Q.data)
        else:
            epi.append((Q, cols))
            n_t += Q.shape[0]
    t_cols = nv + np.arange(n_t)
    t0 = 0
    for Q, cols in epi:
        nq = Q.shape[0]
        tc = t_cols[t0:t0 + nq]
        tid = sp.eye_array(nq, format="csr")
        for sign in (1.0, -1.0):  # +-Q w - t <= 0
            blocks.add_cols(Q, nrow, cols, sign)
            blocks.add_cols(tid, nrow, tc, -1.0)
            row_lb.append(np.full(nq, -INF))
            row_ub.append(np.zeros(nq))
            groups.setdefault("epigraph", []).extend(range(nrow, nrow + nq))
            nrow += nq
        t0 += nq
    ntot = nv + n_t
    c = np.concatenate([c, np.ones(n_t)])
    col_lb = np.concatenate([col_lb, np.zeros(n_t)])
    col_ub = np.concatenate([col_ub, np.full(n_t, INF)])
    integ = np.concatenate([integ, np.zeros(n_t, dtype=np.int32)])
    return MILPArrays(
        c=c, A=blocks.matrix(nrow, ntot),
        row_lb=np.concatenate(row_lb) if row_lb else np.zeros(0),
        row_ub=np.concatenate(row_ub) if row_ub else np.zeros(0),
        col_lb=col_lb, col_ub=col_ub, integrality=integ,
        x_cols=x_cols, u_cols=u_cols, d_cols=d_cols, z_cols=z_cols,
        row_groups={k: np.asarray(v, dtype=np.int64) for k, v in groups.items()},
    )
