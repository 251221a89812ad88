"""The MLD model of a subsystem of n cooperating vehicles and its MILP (paper Section II-C, eqs. 2-13).

State ``x`` (6n): per vehicle ``(px, py, vx, vy)`` (m, m/s), then every vehicle's target
``(xs, ys)`` (m), which stays constant (eq. 2 plus identity rows), so per step only the
initial state changes. Input ``u`` (2n): accelerations ``(ax, ay)`` (m/s^2).
``z`` (n): the polygonal distances ``d_vs`` of each vehicle to its own target (eq. 3).
``delta``: per pair ``i < j`` (lexicographic) the block
``[b_com^1..b_com^ng, b_col^1..b_col^ng, b_col]`` (eqs. 4-12), 2 n_gamma + 1 binaries.

Rows of (1d), with the labels used for size reports:
``dist`` (3), ``com_upper`` (5), ``com_lower`` (6), ``col_upper`` (9), ``col_lower`` (10),
``colsum_upper`` (11), ``colsum_lower`` (12), and the limits ``vlim`` (speed of x^{k+1},
polygon inscribed in |v| <= v_max) and ``alim`` (polygon inscribed in |a| <= a_max).
Predicted positions x^1..x^N stay in the work area, which makes the Big-M constants valid.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from functools import lru_cache
from itertools import combinations
from math import comb

import numpy as np
import scipy.sparse as sp

from ..config import Control
from ..errors import InputError
from ..plant import matrices
from .cftoc import CFTOC, MILPArrays, transcribe
from .mld import MLDSystem, make_mld
from .params import MPCParams

PAPER_LABELS = ("dist", "com_upper", "com_lower", "col_upper", "col_lower",
                "colsum_upper", "colsum_lower")
LIMIT_LABELS = ("vlim", "alim")


@lru_cache(maxsize=None)
def directions(n_gamma: int) -> tuple[np.ndarray, np.ndarray]:
    """``(sin_gamma, cos_gamma)`` for gamma = 1..n_gamma (eq. 3); read-only arrays."""
    ang = 2.0 * np.pi * np.arange(1, n_gamma + 1) / n_gamma
    s, c = np.sin(ang), np.cos(ang)
    s.flags.writeable = c.flags.writeable = False
    return s, c


def polygonal_norm(w: np.ndarray, n_gamma: int) -> np.ndarray:
    """max_gamma of the projections of vectors ``w`` (..., 2): the distance of eq. 3 (m)."""
    s, c = directions(n_gamma)
    w = np.asarray(w, dtype=float)
    return np.max(w[..., :1] * s + w[..., 1:2] * c, axis=-1)


@lru_cache(maxsize=None)
def pairs(n: int) -> tuple[tuple[int, int], ...]:
    """Vehicle pairs i < j in the order of the delta blocks."""
    return tuple(combinations(range(n), 2))


def big_m(params: MPCParams) -> dict[str, float]:
    """Paper-form Big-M / small-m constants from the work-area bounds (eqs. 5-12).

    The projection of a difference of two positions in the work area onto any face
    direction lies in [-R, R] with R = max_gamma(W |sin| + H |cos|).
    """
    c_, a = params.control, params.area
    s, c = directions(c_.n_gamma)
    W, H = a.xmax - a.xmin, a.ymax - a.ymin
    R = float(np.max(W * np.abs(s) + H * np.abs(c)))
    return {"M1": R - c_.d_com_face, "m1": -R - c_.d_com_face,
            "M2": R - c_.d_col_at_steps, "m2": -R - c_.d_col_at_steps,
            "M3": float(c_.n_gamma), "m3": 0.0}


class _Rows:
    """Collects rows ``a_d delta + a_z z + a_u u + a_x x <= rhs`` of (1d)."""

    def __init__(self, nx: int, nu: int, nd: int, nz: int) -> None:
        self.shape = {"d": nd, "z": nz, "u": nu, "x": nx}
        self.ent = {k: ([], [], []) for k in self.shape}
        self.rhs: list[float] = []
        self.labels: list[str] = []

    def add(self, label: str, rhs: float, **terms: dict[int, float]) -> None:
        """Add one row; ``terms`` maps block name ('d','z','u','x') to {index: coefficient}."""
        r = len(self.rhs)
        for block, coeffs in terms.items():
            rows, cols, vals = self.ent[block]
            for j, v in coeffs.items():
                if v != 0.0:
                    rows.append(r)
                    cols.append(j)
                    vals.append(float(v))
        self.rhs.append(float(rhs))
        self.labels.append(label)

    def matrix(self, block: str) -> sp.csr_array:
        rows, cols, vals = self.ent[block]
        return sp.csr_array((vals, (rows, cols)), shape=(len(self.rhs), self.shape[block]))


@dataclass(frozen=True)
class Layout:
    """Index helpers of the state and delta vectors of an n-vehicle subsystem."""

    n: int
    n_gamma: int

    @property
    def nx(self) -> int:
        return 6 * self.n

    @property
    def n_pairs(self) -> int:
        return comb(self.n, 2)

    @property
    def nd(self) -> int:
        return self.n_pairs * (2 * self.n_gamma + 1)

    def pos(self, v: int) -> tuple[int, int]:
        return 4 * v, 4 * v + 1

    def vel(self, v: int) -> tuple[int, int]:
        return 4 * v + 2, 4 * v + 3

    def target(self, v: int) -> tuple[int, int]:
        return 4 * self.n + 2 * v, 4 * self.n + 2 * v + 1

    def com(self, p: int, g: int) -> int:
        return p * (2 * self.n_gamma + 1) + g

    def colg(self, p: int, g: int) -> int:
        return p * (2 * self.n_gamma + 1) + self.n_gamma + g

    def col(self, p: int) -> int:
        return p * (2 * self.n_gamma + 1) + 2 * self.n_gamma


def build_mld(n: int, params: MPCParams, one_sided: bool = False) -> MLDSystem:
    """The MLD system (1b)-(1d) of an n-vehicle subsystem, paper form (eqs. 2-12).

    ``one_sided=True`` keeps only the direction of each implication that the penalties
    need (eq. 5, eq. 10 and eq. 12 as ``sum b - b_col <= n_gamma - 1``); the binaries are
    then no longer forced to their implied values, but every solution maps to a paper
    solution of no higher cost, so the optimum is the same (up to the paper's epsilon).
    Used by :mod:`nbtrack.control.fast`, which also replaces the Big-M constants.
    """
    if n < 1:
        raise InputError("n", n, "at least one vehicle")
    p = params.control
    L, T, ng = Layout(n, p.n_gamma), p.sample_time, p.n_gamma
    s, c = directions(ng)
    Av, Bv = matrices(T)  # eq. 2: the double integrator of nbtrack.plant
    A = sp.block_diag([sp.kron(sp.eye_array(n), Av), sp.eye_array(2 * n)], format="csr")
    B1 = sp.vstack([sp.kron(sp.eye_array(n), Bv), sp.csr_array((2 * n, 2 * n))], format="csr")
    R = _Rows(L.nx, 2 * n, L.nd, n)
    bm, e = big_m(params), p.eps
    dcom, dcol = p.d_com_face, p.d_col_at_steps
    for v in range(n):  # eq. 3: projection of (p_v - target_v) <= d_v
        (px, py), (tx, ty) = L.pos(v), L.target(v)
        for g in range(ng):
            R.add("dist", 0.0, x={px: s[g], py: c[g], tx: -s[g], ty: -c[g]}, z={v: -1.0})
    for q, (i, j) in enumerate(pairs(n)):
        (xi, yi), (xj, yj) = L.pos(i), L.pos(j)
        if one_sided:
            _one_sided_pair_rows(R, L, q, (xi, yi, xj, yj), p, bm, s, c)
            continue
        for g in range(ng):
            proj = {xi: s[g], yi: c[g], xj: -s[g], yj: -c[g]}
            neg = {k: -v for k, v in proj.items()}
            # eq. 5: g1 <= M1 b_com ; eq. 6: g1 >= eps + (m1 - eps)(1 - b_com)
            R.add("com_upper", dcom, x=proj, d={L.com(q, g): -bm["M1"]})
            R.add("com_lower", -dcom - bm["m1"], x=neg, d={L.com(q, g): e - bm["m1"]})
            # eq. 9: g2 <= M2 (1 - b) ; eq. 10: g2 >= eps + (m2 - eps) b
            R.add("col_upper", dcol + bm["M2"], x=proj, d={L.colg(q, g): bm["M2"]})
            R.add("col_lower", -dcol - e, x=neg, d={L.colg(q, g): bm["m2"] - e})
        sum_b = {L.colg(q, g): 1.0 for g in range(ng)}
        # eq. 11: ng - sum b <= M3 (1 - b_col) ; eq. 12: ng - sum b >= eps + (m3 - eps) b_col
        R.add("colsum_upper", bm["M3"] - ng,
              d={**{k: -1.0 for k in sum_b}, L.col(q): bm["M3"]})
        R.add("colsum_lower", ng - e, d={**sum_b, L.col(q): bm["m3"] - e})
    for v in range(n):  # speed of x^{k+1} = v^k + T a^k, and acceleration, inside polygons
        (vx, vy), (ax, ay) = L.vel(v), (2 * v, 2 * v + 1)
        for g in range(ng):
            R.add("vlim", p.v_face, x={vx: s[g], vy: c[g]}, u={ax: T * s[g], ay: T * c[g]})
    for v in range(n):
        for g in range(ng):
            R.add("alim", p.a_face, u={2 * v: s[g], 2 * v + 1: c[g]})
    # (1d) is E2 d + E3 z <= E1 u + E4 x + E5, the rows are a_d d + a_z z + a_u u + a_x x <= rhs
    return make_mld(A, B1, nd=L.nd, nz=n, E1=-R.matrix("u"), E2=R.matrix("d"),
                    E3=R.matrix("z"), E4=-R.matrix("x"), E5=np.array(R.rhs),
                    row_labels=R.labels)


def _one_sided_pair_rows(R: _Rows, L: Layout, p: int, idx: tuple[int, int, int, int],
                         ctl: Control, bm: dict, s: np.ndarray, c: np.ndarray) -> None:
    """Rows of pair ``p`` that force the penalised binaries (eqs. 5, 10, 12)."""
    xi, yi, xj, yj = idx
    for g in range(ctl.n_gamma):
        proj = {xi: s[g], yi: c[g], xj: -s[g], yj: -c[g]}
        R.add("com_upper", ctl.d_com_face, x=proj, d={L.com(p, g): -bm["M1"]})  # eq. 5
        R.add("col_lower", -ctl.d_col_at_steps - ctl.eps, x={k: -v for k, v in proj.items()},
              d={L.colg(p, g): bm["m2"] - ctl.eps})  # eq. 10
    # eq. 12 on integers: b_col = 0 => not all b_col^gamma = 1
    R.add("colsum_one_sided", ctl.n_gamma - 1.0,
          d={**{L.colg(p, g): 1.0 for g in range(ctl.n_gamma)}, L.col(p): -1.0})


def build_cftoc(n: int, params: MPCParams, mld: MLDSystem | None = None) -> CFTOC:
    """Problem (1) with the cost of eq. 13 for an n-vehicle subsystem."""
    mld = build_mld(n, params) if mld is None else mld
    p, a = params.control, params.area
    L = Layout(n, p.n_gamma)
    pen = []
    for q in range(L.n_pairs):  # eq. 13: q_delta (b_col + sum_gamma b_com), pairs i < j
        pen += [L.com(q, g) for g in range(p.n_gamma)] + [L.col(q)]
    Q2 = sp.csr_array((np.full(len(pen), p.q_delta), (np.arange(len(pen)), pen)),
                      shape=(len(pen), L.nd))
    x_lb, x_ub = np.full(L.nx, -np.inf), np.full(L.nx, np.inf)
    for v in range(n):  # the work area (SPEC 8: it makes the Big-M constants valid)
        (px, py) = L.pos(v)
        x_lb[px], x_ub[px] = a.xmin, a.xmax
        x_lb[py], x_ub[py] = a.ymin, a.ymax
    return CFTOC(mld=mld, N=p.horizon, Q1=p.q_u * sp.eye_array(2 * n, format="csr"),
                 Q2=Q2, Q3=p.q_z * sp.eye_array(n, format="csr"),
                 x_lb=x_lb, x_ub=x_ub, z_lb=np.zeros(n))


@dataclass(frozen=True)
class Plan:
    """A decoded solution over the horizon.

    ``states`` (N+1, n, 4), ``inputs`` (N, n, 2), ``d`` (N, n) target distances (m),
    ``b_com`` / ``b_col_g`` (N, pairs, n_gamma) and ``b_col`` (N, pairs), rounded to 0/1.
    """

    states: np.ndarray
    inputs: np.ndarray
    d: np.ndarray
    b_com: np.ndarray
    b_col_g: np.ndarray
    b_col: np.ndarray


class KeepsLastPlan:
    """``last_plan``, the :class:`Plan` of a formulation's last solve (None without a solution),
    decoded only when read: the controller applies only the own vehicle's inputs
    (:meth:`SubsystemModel.own_inputs`); the whole plan is for tests and diagnostics."""

    _plan_source: tuple | None = None  # (decode, column vector) of the last solution
    _plan: Plan | None = None

    def _keep_plan(self, decode, sol: np.ndarray | None) -> None:
        self._plan_source, self._plan = (None if sol is None else (decode, sol)), None

    @property
    def last_plan(self) -> Plan | None:
        if self._plan is None and self._plan_source is not None:
            decode, sol = self._plan_source
            self._plan = decode(sol)
        return self._plan


@dataclass(frozen=True)
class SubsystemModel:
    """The model of an n-vehicle subsystem (eqs. 2-13) and its MILP, built once per size
    (paper form, or the one-sided form of :mod:`nbtrack.control.fast`)."""

    n: int
    params: MPCParams
    mld: MLDSystem
    cftoc: CFTOC
    milp: MILPArrays

    @property
    def layout(self) -> Layout:
        return Layout(self.n, self.params.control.n_gamma)

    def initial_state(self, states: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """MLD state x^0 from vehicle states (n, 4) and targets (n, 2)."""
        st = np.asarray(states, dtype=float).reshape(self.n, 4)
        tg = np.asarray(targets, dtype=float).reshape(self.n, 2)
        x0 = np.concatenate([st.ravel(), tg.ravel()])
        if not np.isfinite(x0).all():
            raise InputError("states", "non-finite", "finite states and targets")
        return x0

    def counts(self) -> dict[str, int]:
        """Problem size: the paper's inequalities and binaries per step, and the totals."""
        per_step = {lab: self.mld.count(lab) for lab in PAPER_LABELS + LIMIT_LABELS}
        return {
            "ineq_per_step": sum(per_step[lab] for lab in PAPER_LABELS),
            "limit_rows_per_step": sum(per_step[lab] for lab in LIMIT_LABELS),
            "binaries_per_step": self.mld.nd,
            **{f"rows_{k}": v for k, v in per_step.items()},
            "n_rows": self.milp.n_rows, "n_cols": self.milp.n_cols,
            "n_binaries": self.milp.n_binaries,
        }

    def own_inputs(self, sol: np.ndarray, own: int) -> np.ndarray:
        """Vehicle ``own``'s planned inputs (N, 2) in m/s^2 from a MILP column vector: the
        :meth:`decode` plan's ``inputs[:, own, :]`` (a new array) without decoding the rest."""
        return sol[self.milp.u_cols[:, 2 * own:2 * own + 2]]

    def decode(self, sol: np.ndarray) -> Plan:
        """Split a MILP column vector into a :class:`Plan`."""
        m, n, N = self.milp, self.n, self.params.control.horizon
        L, ng = self.layout, self.params.control.n_gamma
        xs = sol[m.x_cols][:, :4 * n].reshape(N + 1, n, 4)
        us = sol[m.u_cols].reshape(N, n, 2)
        d = np.abs(np.rint(sol[m.d_cols])).reshape(N, L.n_pairs, 2 * ng + 1)
        return Plan(states=xs, inputs=us, d=sol[m.z_cols], b_com=d[:, :, :ng],
                    b_col_g=d[:, :, ng:2 * ng], b_col=d[:, :, 2 * ng])


#: weight (cost per m/s^2) of the tie-breaking perturbation of the input costs
TIE_BREAK_ETA = 1e-4


@lru_cache(maxsize=None)
def _primes(count: int) -> tuple[int, ...]:
    out: list[int] = []
    c = 2
    while len(out) < count:
        if all(c % p for p in out if p * p <= c):
            out.append(c)
        c += 1
    return tuple(out)


def tie_break_weights(n: int, horizon: int) -> np.ndarray:
    """The tie-break sequence ``r`` (horizon, 2n) in (-1, 1), in the order of the input
    columns (step k, vehicle v, axis a): ``r_j = 2 frac(sqrt(p_j)) - 1`` with ``p_j`` the j-th
    prime, j = a + 2 v + 2 n k. Fixed and deterministic; the square roots of distinct primes are
    linearly independent over the rationals, so no integer combination of the weights vanishes
    (a Weyl sequence frac(j phi) is linear in j and left ties between plans that shift an input
    from one step to the next); well spread: for n = 3, N = 5 adjacent weights are >= 0.0126
    apart, so eta times a difference of two weights is >= 1.3e-6, 13x HiGHS's dual
    feasibility tolerance."""
    m = 2 * n * horizon
    p = np.array(_primes(m), dtype=float)
    return (2.0 * np.mod(np.sqrt(p), 1.0) - 1.0).reshape(horizon, 2 * n)


def tie_break_bound(n: int, params: MPCParams) -> float:
    """B = eta max|r| a_max (number of u entries): the most the tie-break term
    ``eta r . u`` can add to or take from the cost of any plan (|u_j| <= a_max per entry), so
    the plan applied is within 2 B of the true optimum's cost (paper scenario, 3 vehicles,
    N = 5, a_max = 3 m/s^2: B = 1e-4 * 0.900 * 3 * 30 = 8.1e-3, against costs of ~1e4)."""
    c = params.control
    r = tie_break_weights(n, c.horizon)
    return TIE_BREAK_ETA * float(np.abs(r).max()) * c.a_max * r.size


def build_subsystem_model(n: int, params: MPCParams, one_sided: bool = False) -> SubsystemModel:
    """Build the model of an n-vehicle subsystem (paper form unless ``one_sided``).

    The cost of eq. 13 gets a fixed generic perturbation on the input columns,
    ``c_u += TIE_BREAK_ETA * r`` (:func:`tie_break_weights`), the same in the paper and the
    one-sided form (and so in the fast formulation's relaxations and reduced MILPs): degenerate
    optima (ties) are then broken by the cost, not by whatever basis the solver holds, so the
    plan does not depend on the solves before it. eta = 1e-4 is 1000x HiGHS's dual
    feasibility tolerance (1e-7) and changes a plan's cost by at most
    :func:`tie_break_bound` (B; the applied plan is within 2 B of the true optimum's cost).
    """
    mld = build_mld(n, params, one_sided)
    prob = build_cftoc(n, params, mld)
    milp = transcribe(prob)
    c = milp.c.copy()
    c[milp.u_cols] += TIE_BREAK_ETA * tie_break_weights(n, params.control.horizon)
    milp = replace(milp, c=c)
    return SubsystemModel(n=n, params=params, mld=mld, cftoc=prob, milp=milp)


def paper_counts(n: int, n_gamma: int) -> tuple[int, int]:
    """The paper's formula: (inequalities, binaries) per step (Section II-C, problem size)."""
    c2 = comb(n, 2)
    return n * n_gamma + 4 * n_gamma * c2 + 2 * c2, c2 * (2 * n_gamma + 1)
