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


@dataclass(frozen=True)
class _Columns:
    """Where each variable of the MILP sits: x^0..x^N, u^0.., delta^0.., z^0.., then epigraphs."""

    x: np.ndarray
    u: np.ndarray
    d: np.ndarray
    z: np.ndarray

    @classmethod
    def of(cls, m: MLDSystem, N: int) -> "_Columns":
        x = np.arange((N + 1) * m.nx).reshape(N + 1, m.nx)
        u = x.size + np.arange(N * m.nu).reshape(N, m.nu)
        d = x.size + u.size + np.arange(N * m.nd).reshape(N, m.nd)
        z = x.size + u.size + d.size + np.arange(N * m.nz).reshape(N, m.nz)
        return cls(x, u, d, z)

    @property
    def n(self) -> int:
        return self.x.size + self.u.size + self.d.size + self.z.size


def _column_bounds(prob: CFTOC, cols: _Columns) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Column bounds and integrality: the blocks' bounds at every step (x from x^1), binaries in [0, 1]."""
    m, N = prob.mld, prob.N
    col_lb, col_ub = np.full(cols.n, -INF), np.full(cols.n, INF)
    integ = np.zeros(cols.n, dtype=np.int32)
    xl, xu = _block_bounds(m.nx, prob.x_lb, prob.x_ub)
    ul, uu = _block_bounds(m.nu, prob.u_lb, prob.u_ub)
    zl, zu = _block_bounds(m.nz, prob.z_lb, prob.z_ub)
    for k in range(N):
        col_lb[cols.x[k + 1]], col_ub[cols.x[k + 1]] = xl, xu
        col_lb[cols.u[k]], col_ub[cols.u[k]] = ul, uu
        col_lb[cols.d[k]], col_ub[cols.d[k]] = 0.0, 1.0
        col_lb[cols.z[k]], col_ub[cols.z[k]] = zl, zu
        integ[cols.d[k]] = 1
        if m.n_ub:
            bu = cols.u[k, m.nu - m.n_ub:]
            integ[bu] = 1
            col_lb[bu], col_ub[bu] = np.maximum(col_lb[bu], 0), np.minimum(col_ub[bu], 1)
    if m.n_xb:
        bx = cols.x[1:, m.nx - m.n_xb:].ravel()
        integ[bx] = 1
        col_lb[bx], col_ub[bx] = np.maximum(col_lb[bx], 0), np.minimum(col_ub[bx], 1)
    return col_lb, col_ub, integ


class _RowBuilder:
    """The MILP's rows as they are added: the matrix blocks, the row bounds and the named groups."""

    def __init__(self) -> None:
        self.blocks = _Blocks()
        self.lb: list[np.ndarray] = []
        self.ub: list[np.ndarray] = []
        self.groups: dict[str, list[int]] = {}
        self.n = 0

    def close(self, count: int, lb: np.ndarray, ub: np.ndarray, labels) -> None:
        """End a group of ``count`` rows with these bounds; ``labels`` one name or one per row."""
        self.lb.append(lb)
        self.ub.append(ub)
        names = [labels] * count if isinstance(labels, str) else [str(lab) for lab in labels]
        for i, lab in enumerate(names):
            self.groups.setdefault(lab, []).append(self.n + i)
        self.n += count


def _dynamics_rows(rows: _RowBuilder, m: MLDSystem, cols: _Columns, N: int) -> None:
    """(1b): ``x^{k+1} - A x^k - B1 u^k - B2 d^k - B3 z^k = 0`` for k = 0..N-1."""
    eye = sp.eye_array(m.nx, format="csr")
    for k in range(N):
        b = rows.blocks
        b.add_cols(eye, rows.n, cols.x[k + 1])
        b.add_cols(m.A, rows.n, cols.x[k], -1.0)
        b.add_cols(m.B1, rows.n, cols.u[k], -1.0)
        b.add_cols(m.B2, rows.n, cols.d[k], -1.0)
        b.add_cols(m.B3, rows.n, cols.z[k], -1.0)
        rows.close(m.nx, np.zeros(m.nx), np.zeros(m.nx), "dynamics")


def _inequality_rows(rows: _RowBuilder, m: MLDSystem, cols: _Columns, N: int) -> None:
    """(1d): ``E2 d^k + E3 z^k - E1 u^k - E4 x^k <= E5`` for k = 0..N-1, grouped by row label."""
    labels = np.asarray(m.row_labels) if m.nrows else np.zeros(0, dtype=str)
    for k in range(N):
        b = rows.blocks
        b.add_cols(m.E2, rows.n, cols.d[k])
        b.add_cols(m.E3, rows.n, cols.z[k])
        b.add_cols(m.E1, rows.n, cols.u[k], -1.0)
        b.add_cols(m.E4, rows.n, cols.x[k], -1.0)
        rows.close(m.nrows, np.full(m.nrows, -INF), m.E5.astype(float), labels)


def _objective(prob: CFTOC, cols: _Columns, col_lb: np.ndarray, rows: _RowBuilder) -> tuple[np.ndarray, int]:
    """(1a): the cost vector; a term that is not linear as it stands gets epigraph columns
    ``t >= +-(Q w)`` (rows added to ``rows``). Returns the cost of the existing columns and the
    number of epigraph columns (each of cost 1)."""
    N = prob.N
    c = np.zeros(cols.n)
    terms = [(prob.Q1, cols.u[k]) for k in range(N)] + [(prob.Q2, cols.d[k]) for k in range(N)]
    terms += [(prob.Q3, cols.z[k]) for k in range(N)] + [(prob.Q4, cols.x[k]) for k in range(N)]
    terms += [(prob.P, cols.x[N])]
    epi: list[tuple[sp.csr_array, np.ndarray]] = []
    for Q, cc in terms:
        if Q is None or sp.csr_array(Q).nnz == 0:
            continue
        Q = sp.csr_array(Q)
        if _is_direct(Q, col_lb[cc]):
            np.add.at(c, cc[Q.indices], Q.data)
        else:
            epi.append((Q, cc))
    t0 = cols.n
    for Q, cc in epi:
        nq = Q.shape[0]
        tc = t0 + np.arange(nq)
        for sign in (1.0, -1.0):  # +-Q w - t <= 0
            rows.blocks.add_cols(Q, rows.n, cc, sign)
            rows.blocks.add_cols(sp.eye_array(nq, format="csr"), rows.n, tc, -1.0)
            rows.close(nq, np.full(nq, -INF), np.zeros(nq), "epigraph")
        t0 += nq
    return c, t0 - cols.n


def transcribe(prob: CFTOC) -> MILPArrays:
    """Transcribe problem (1) into :class:`MILPArrays` (sparse, non-condensed)."""
    cols = _Columns.of(prob.mld, prob.N)
    col_lb, col_ub, integ = _column_bounds(prob, cols)
    rows = _RowBuilder()
    _dynamics_rows(rows, prob.mld, cols, prob.N)
    _inequality_rows(rows, prob.mld, cols, prob.N)
    c, n_t = _objective(prob, cols, col_lb, rows)
    return MILPArrays(
        c=np.concatenate([c, np.ones(n_t)]), A=rows.blocks.matrix(rows.n, cols.n + n_t),
        row_lb=np.concatenate(rows.lb) if rows.lb else np.zeros(0),
        row_ub=np.concatenate(rows.ub) if rows.ub else np.zeros(0),
        col_lb=np.concatenate([col_lb, np.zeros(n_t)]), col_ub=np.concatenate([col_ub, np.full(n_t, INF)]),
        integrality=np.concatenate([integ, np.zeros(n_t, dtype=np.int32)]),
        x_cols=cols.x, u_cols=cols.u, d_cols=cols.d, z_cols=cols.z,
        row_groups={k: np.asarray(v, dtype=np.int64) for k, v in rows.groups.items()},
    )
