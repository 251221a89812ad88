"""An exact fast formulation of one controller step (issue 7).

It solves the same problem as the paper's formulation (same optimum, up to the paper's
epsilon in eqs. 6, 10, 12) with far fewer binaries:

1. **One-sided implications** (:func:`~nbtrack.control.subsystem.build_mld` with
   ``one_sided=True``): only the direction of each Big-M implication that the penalties
   need is kept (eqs. 5, 10, 12).
2. **Reachability**: from the initial state, each vehicle's position at step k lies in
   the intersection of two discs (acceleration-only and speed-only reach) and the work
   area, which bounds every projection ``e_gamma . (p_i - p_j)`` to ``[L, U]``.
   A binary whose condition cannot switch inside ``[L, U]`` is fixed (its row dropped,
   a fixed 1 adds its penalty as a constant), and the Big-M constants of the others are
   the tight ``U - d_com`` and ``L - d_col`` instead of the work area's.
3. **Decomposition**: the vehicles left coupled by a kept binary form a graph; only the
   controlled vehicle's component matters for its input. A vehicle with no coupling left
   solves its own LP in a persistent HiGHS model (only the initial state changes).

4. **A small branch and bound on a persistent LP**: the one-sided template of each size
   is kept as one relaxed (continuous) HiGHS LP per vehicle; per step only bounds (the
   initial state, the fixed binaries), the Big-M coefficients and the eq. 12 right-hand
   sides change, and the dual simplex restarts from the last basis. With the q_delta
   penalties the relaxation is usually integral at the root; otherwise a depth-first
   branch and bound over the few free binaries finishes the job, and past a node limit
   HiGHS's MIP solver gets the reduced model (binaries fixed, rows dropped).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, fields
from functools import lru_cache, partial
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp

from .backend import SolveResult, persistent_model, solve_once, write_mps
from .cftoc import MILPArrays
from .highs import HighsSolver
from .params import MPCParams
from .subsystem import KeepsLastPlan, Layout, Plan, SubsystemModel, build_subsystem_model, directions, pairs

from .state import SolverState

if TYPE_CHECKING:
    from .formulation import Models

_SAFETY = 1e-6  # m added to the reach bounds against round-off


@lru_cache(maxsize=16)
def _reach_constants(params: MPCParams) -> tuple:
    """What :func:`reach_bounds` needs that depends on the parameters only."""
    p, a = params.control, params.area
    s, c = directions(p.n_gamma)
    k = np.arange(p.horizon, dtype=float)
    T = p.sample_time
    r1 = 0.5 * p.a_max * T ** 2 * k ** 2                       # (N,)
    box_lo = np.minimum(s * a.xmin, s * a.xmax) + np.minimum(c * a.ymin, c * a.ymax)
    box_hi = np.maximum(s * a.xmin, s * a.xmax) + np.maximum(c * a.ymin, c * a.ymax)
    return s, c, k * T, r1[:, None, None], box_lo, box_hi, k * T * p.a_max


def reach_bounds(states: np.ndarray, params: MPCParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (lo, hi), each (N, n, n_gamma), of ``e_gamma . p_v^k`` for k = 0..N-1 (m).

    Disc 1: centre ``p0 + k T v0``, radius ``a_max T^2 k^2 / 2`` (acceleration only).
    Disc 2: centre ``p0``, radius ``sum_j (T |v^j| + T^2 a_max / 2)`` with
    ``|v^j| <= min(v_max, |v0| + j T a_max)`` for j >= 1 (speed). For k >= 1 also the work
    area. All three hold for every feasible plan, so the bounds are valid.
    """
    p = params.control
    s, c, kT, r1, box_lo, box_hi, jTa = _reach_constants(params)
    st = np.asarray(states, dtype=float).reshape(-1, 4)
    T = p.sample_time
    p0 = st[:, 0:1] * s + st[:, 1:2] * c                        # (n, g)
    v0 = st[:, 2:3] * s + st[:, 3:4] * c
    spd0 = np.hypot(st[:, 2], st[:, 3])                          # (n,)
    spd = np.minimum(spd0[:, None] + jTa, p.v_max)               # (n, N) bound on |v^j|
    spd[:, 0] = spd0
    step = T * spd + 0.5 * T * T * p.a_max
    r2 = np.zeros_like(step)
    np.cumsum(step[:, :-1], axis=1, out=r2[:, 1:])
    c1 = p0[None] + kT[:, None, None] * v0[None]                 # (N, n, g)
    lo = np.maximum(c1 - r1, p0[None] - r2.T[:, :, None])
    hi = np.minimum(c1 + r1, p0[None] + r2.T[:, :, None])
    lo[1:] = np.maximum(lo[1:], box_lo)
    hi[1:] = np.minimum(hi[1:], box_hi)
    return lo - _SAFETY, hi + _SAFETY


def pair_bounds(states: np.ndarray, params: MPCParams) -> tuple[np.ndarray, np.ndarray]:
    """Bounds (L, U), each (N, pairs, n_gamma), of ``e_gamma . (p_i - p_j)`` (m)."""
    lo, hi = reach_bounds(states, params)
    n = lo.shape[1]
    ii = np.array([i for i, _ in pairs(n)], dtype=int)
    jj = np.array([j for _, j in pairs(n)], dtype=int)
    return lo[:, ii] - hi[:, jj], hi[:, ii] - lo[:, jj]


@dataclass(frozen=True)
class Pruning:
    """Which binaries of a step stay free (N, pairs, n_gamma / N, pairs masks)."""

    com_keep: np.ndarray
    com_one: np.ndarray
    colg_keep: np.ndarray
    colg_one: np.ndarray
    col_keep: np.ndarray
    col_one: np.ndarray
    L: np.ndarray
    U: np.ndarray

    @property
    def constant(self) -> int:
        """Number of penalised binaries fixed to 1 (each costs q_delta)."""
        return int(self.com_one.sum() + self.col_one.sum())

    def subset(self, vehicles: list[int], n: int) -> "Pruning":
        """The pruning of the sub-subsystem ``vehicles`` (sorted) of an ``n``-vehicle one:
        the same bounds, so the same fixings, as :func:`prune` of those vehicles alone."""
        index = {pq: q for q, pq in enumerate(pairs(n))}
        sel = [index[(vehicles[a], vehicles[b])] for a, b in pairs(len(vehicles))]
        return Pruning(*(getattr(self, f.name)[:, sel] for f in fields(self)))

    def coupled_pairs(self) -> np.ndarray:
        """Per pair: True when a binary of it is still free at some step."""
        return self.com_keep.any(axis=(0, 2)) | self.col_keep.any(axis=0)


def prune(states: np.ndarray, params: MPCParams) -> Pruning:
    """Fix every binary whose condition cannot switch within the reach bounds.

    com: ``U <= d_com`` => b_com = 0; ``L > d_com`` => b_com = 1 (eq. 5 forces it).
    col: some gamma with ``L >= d_col + eps`` => no collision possible, b_col = 0;
    otherwise ``U < d_col + eps`` => b_col^gamma = 1 (eq. 10 forces it), and when all
    are fixed so, b_col = 1 (eq. 12 forces it).
    """
    L, U = pair_bounds(states, params)
    p = params.control
    dc, dl, e = p.d_com_face, p.d_col_at_steps, p.eps
    com_one = L > dc
    com_keep = (U > dc) & ~com_one
    maybe = ~np.any(L >= dl + e, axis=2)                       # (N, P) collision possible
    colg_keep = maybe[..., None] & (U >= dl + e)
    colg_one = maybe[..., None] & ~colg_keep
    col_keep = maybe & colg_keep.any(axis=2)
    col_one = maybe & ~col_keep
    return Pruning(com_keep, com_one, colg_keep, colg_one, col_keep, col_one, L, U)


class FastTemplate:
    """The one-sided model of one subsystem size and the index maps to cut it down."""

    def __init__(self, n: int, params: MPCParams):
        self.n, self.params = n, params
        self.model: SubsystemModel = build_subsystem_model(n, params, one_sided=True)
        ng, N = params.control.n_gamma, params.control.horizon
        m, lay = self.model.milp, Layout(n, ng)
        P = lay.n_pairs
        self.A = sp.csr_array(m.A)
        self.A.sort_indices()
        g = np.arange(ng)
        pp = np.arange(P)
        self.com_cols = m.d_cols[:, [lay.com(q, h) for q in pp for h in g]].reshape(N, P, ng)
        self.colg_cols = m.d_cols[:, [lay.colg(q, h) for q in pp for h in g]].reshape(N, P, ng)
        self.col_cols = m.d_cols[:, [lay.col(q) for q in pp]].reshape(N, P)
        grp = m.row_groups
        self.com_rows = grp.get("com_upper", np.zeros(0, int)).reshape(N, P, ng)
        self.colg_rows = grp.get("col_lower", np.zeros(0, int)).reshape(N, P, ng)
        self.sum_rows = grp.get("colsum_one_sided", np.zeros(0, int)).reshape(N, P)
        self.com_pos = self._positions(self.com_rows, self.com_cols)
        self.colg_pos = self._positions(self.colg_rows, self.colg_cols)
        self.binary = m.integrality.astype(bool)

    def _positions(self, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """Index into ``A.data`` of each (row, col) entry (same shape as rows)."""
        out = np.empty(rows.shape, dtype=np.int64)
        for idx in np.ndindex(rows.shape):
            r, cidx = rows[idx], cols[idx]
            lo, hi = self.A.indptr[r], self.A.indptr[r + 1]
            out[idx] = lo + np.searchsorted(self.A.indices[lo:hi], cidx)
        return out

    def reduced(self, pr: Pruning) -> tuple[MILPArrays, np.ndarray]:
        """The step's MILP with fixed binaries removed and tight Big-M; and its columns."""
        p, m = self.params.control, self.model.milp
        data = self.A.data.copy()
        data[self.com_pos] = -(pr.U - p.d_com_face)             # eq. 5 with M = U - d_com
        data[self.colg_pos] = (pr.L - p.d_col_at_steps) - p.eps  # eq. 10 with m = L - d_col
        row_ub = m.row_ub.copy()
        row_ub[self.sum_rows] -= pr.colg_one.sum(axis=2)        # fixed ones leave eq. 12
        keep_col = ~self.binary
        keep_col[self.com_cols[pr.com_keep]] = True
        keep_col[self.colg_cols[pr.colg_keep]] = True
        keep_col[self.col_cols[pr.col_keep]] = True
        keep_row = np.ones(m.n_rows, dtype=bool)
        keep_row[self.com_rows[~pr.com_keep]] = False
        keep_row[self.colg_rows[~pr.colg_keep]] = False
        keep_row[self.sum_rows[~pr.col_keep]] = False
        A = sp.csr_array((data, self.A.indices, self.A.indptr), shape=self.A.shape)
        cols = np.flatnonzero(keep_col)
        A = A[np.flatnonzero(keep_row)][:, cols]
        red = MILPArrays(
            c=m.c[cols], A=sp.csc_array(A), row_lb=m.row_lb[keep_row], row_ub=row_ub[keep_row],
            col_lb=m.col_lb[cols], col_ub=m.col_ub[cols], integrality=m.integrality[cols],
            x_cols=m.x_cols, u_cols=m.u_cols, d_cols=m.d_cols, z_cols=m.z_cols,
            offset=p.q_delta * pr.constant)
        return red, cols


def implied_plan(model: SubsystemModel, sol: np.ndarray) -> Plan:
    """A :class:`Plan` whose binaries are the values eqs. 4, 7, 8 imply for its positions."""
    plan = model.decode(sol)
    p = model.params.control
    s, c = directions(p.n_gamma)
    ii = [i for i, _ in pairs(model.n)]
    jj = [j for _, j in pairs(model.n)]
    w = plan.states[:-1, ii, :2] - plan.states[:-1, jj, :2]     # (N, P, 2)
    proj = w[..., :1] * s + w[..., 1:2] * c
    half = 0.5 * p.eps  # the eps band separates the two cases (round-off aside)
    b_com = (proj - p.d_com_face > half).astype(float)
    b_colg = (proj - p.d_col_at_steps < half).astype(float)
    return Plan(plan.states, plan.inputs, plan.d, b_com, b_colg, b_colg.min(axis=2))


class FastFormulation(KeepsLastPlan):
    """Exact fast step solver for one subsystem size (see the module docstring).

    ``decompose=False`` always solves the whole subsystem (its objective is then the
    paper's optimum); with ``decompose=True`` the objective covers only the controlled
    vehicle's component. ``max_nodes`` bounds the own branch and bound before HiGHS's MIP
    solver takes over. ``models`` holds the one-vehicle model and the templates of every size
    (:meth:`Models.build <nbtrack.control.formulation.Models.build>` with ``fast``); ``state``
    holds the vehicle's persistent LPs (the own LP and one relaxed LP per size): one vehicle's
    formulations of every subsystem size share it, so each LP keeps the basis of that
    vehicle's last step of its size.
    """

    def __init__(self, models: "Models", n: int, decompose: bool = True, max_nodes: int = 400,
                 state: SolverState | None = None):
        self.params, self.n, self.decompose, self.max_nodes = models.params, n, decompose, max_nodes
        self._models = models
        self._state = SolverState() if state is None else state
        self._one = models.model(1)
        self.n_binaries = 0
        self.last_vehicles: tuple[int, ...] = ()
        self.last_path = ""

    def _template(self, n: int) -> FastTemplate:
        return self._models.template(n)

    def _lp(self, n: int):
        """The persistent LP of ``n`` vehicles: the own HiGHS LP for 1, else a :class:`RelaxedLP`."""
        st, p = self._state, self.params.control
        if n == 1:
            if st.own_lp is None:
                st.own_lp = HighsSolver(self._one.milp, p.time_limit, p.mip_rel_gap)
            return st.own_lp
        if n not in st.relaxed:
            st.relaxed[n] = RelaxedLP(self._template(n), self.params)
        return st.relaxed[n]

    def _component(self, pr: Pruning, own: int) -> list[int]:
        """Vehicles coupled to ``own`` through free binaries (sorted)."""
        edges = [pq for pq, keep in zip(pairs(self.n), pr.coupled_pairs()) if keep]
        comp, grow = {own}, True
        while grow:
            grow = False
            for i, j in edges:
                if (i in comp) != (j in comp):
                    comp |= {i, j}
                    grow = True
        return sorted(comp)

    def _clearly_alone(self, st: np.ndarray, own: int) -> bool:
        """A cheap sufficient test that every pair with ``own`` is pruned whole: with
        reach radii R (speed disc at k = N-1), a pair at Euclidean distance D has
        projections within D + R_i + R_j, and one of at least D cos(pi/n_gamma) - R_i - R_j.
        Scalar arithmetic (a few vehicles: cheaper than arrays), stopping at the first pair."""
        if not self.decompose:
            return False
        p = self.params.control
        T, a, N = p.sample_time, p.a_max, p.horizon
        vm, cosg = p.v_max, math.cos(math.pi / p.n_gamma)
        rise = [j * T * a for j in range(1, N - 1)]
        rest = (N - 1) * 0.5 * T * T * a + _SAFETY
        rows = st.tolist()

        def radius(v: int) -> float:
            s0 = math.hypot(rows[v][2], rows[v][3])
            return T * sum([s0] + [min(vm, s0 + r) for r in rise]) + rest

        r_own, (xo, yo) = radius(own), rows[own][:2]
        for j, row in enumerate(rows):
            if j == own:
                continue
            d = math.hypot(xo - row[0], yo - row[1])
            r = r_own + radius(j)
            if not (d * cosg - r >= p.d_col_at_steps + p.eps and d + r <= p.d_com_face):
                return False
        return True

    def solve(self, states, targets, own: int = 0) -> tuple[SolveResult, np.ndarray | None]:
        """Solve the step; returns the result and vehicle ``own``'s inputs (N, 2)."""
        t0 = time.perf_counter()
        st = np.asarray(states, dtype=float).reshape(-1, 4)
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        vehicles = list(range(self.n))
        if self.n > 1 and self._clearly_alone(st, own):
            res, u = self._solve_alone(st[own], tg[own], own)
            return SolveResult(res.status, res.has_solution, res.objective, res.x,
                               time.perf_counter() - t0, res.mip_gap, res.nodes), u
        pr = prune(st, self.params) if self.n > 1 else None
        if self.decompose and pr is not None:
            vehicles = self._component(pr, own)
            if len(vehicles) < self.n:
                pr = pr.subset(vehicles, self.n) if len(vehicles) > 1 else None
        if pr is None:
            res, u = self._solve_alone(st[own], tg[own], own)
        else:
            res, u = self._solve_coupled(st[vehicles], tg[vehicles], vehicles.index(own), pr,
                                         vehicles, t0)
        return SolveResult(res.status, res.has_solution, res.objective, res.x,
                           time.perf_counter() - t0, res.mip_gap, res.nodes), u

    def _solve_alone(self, st, tg, own: int) -> tuple[SolveResult, np.ndarray | None]:
        """The own vehicle's LP in a persistent model (no coupling left)."""
        self.n_binaries, self.last_vehicles, self.last_path = 0, (own,), "alone"
        res = self._lp(1).solve(self._one.initial_state(st[None], tg[None]))
        self._keep_plan(self._one.decode, res.x if res.has_solution else None)
        if not res.has_solution:
            return res, None
        return res, self._one.own_inputs(res.x, 0)

    def _solve_coupled(self, st, tg, own: int, pr: Pruning, vehicles: list[int],
                       t0: float) -> tuple[SolveResult, np.ndarray | None]:
        """Branch and bound on the persistent relaxed LP; HiGHS MIP past the node limit."""
        m = len(vehicles)
        tpl, lp = self._template(m), self._lp(m)
        x0 = tpl.model.initial_state(st, tg)
        lb, ub = lp.setup(x0, pr)
        self.n_binaries = int(np.count_nonzero(ub > lb))
        self.last_vehicles = tuple(vehicles)
        deadline = t0 + self.params.control.time_limit
        status, obj, x, nodes = lp.branch_and_bound(lb, ub, deadline, self.max_nodes)
        self.last_path = f"bnb {nodes} nodes"
        if status == "node_limit" or status.startswith("lp "):
            kept_obj, kept_x = obj, x  # the branch and bound's incumbent (None if none)
            red, cols = tpl.reduced(pr)
            flb, fub = tpl.model.milp.bounds_for(x0)
            left = max(deadline - time.perf_counter(), 1e-3)
            res = solve_once(red, flb[cols], fub[cols], left, self.params.control.mip_rel_gap)
            self.last_path += " + highs mip"
            status, obj, nodes = res.status, res.objective, nodes + res.nodes
            x = None
            if res.has_solution:
                x = np.zeros(tpl.model.milp.n_cols)
                x[cols] = res.x
            if kept_x is not None and (x is None or obj > kept_obj):
                # HiGHS found nothing better in the time left: keep the incumbent
                x, obj = kept_x, kept_obj
                status = status if status == "time_limit" else "incumbent"
                self.last_path += " (incumbent kept)"
        self._keep_plan(partial(implied_plan, tpl.model), x)
        if x is None:
            return SolveResult(status, False, float("nan"), None, 0.0, nodes=nodes), None
        return SolveResult(status, True, obj, x, 0.0, nodes=nodes), tpl.model.own_inputs(x, own)

    def write(self, path: str, states, targets) -> SolveResult:
        """Solve the step without decomposition and write its reduced MILP to ``path``."""
        st = np.asarray(states, dtype=float).reshape(-1, 4)
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        keep, self.decompose = self.decompose, False
        try:
            res, _ = self.solve(st, tg)
        finally:
            self.decompose = keep
        if self.n == 1:
            milp = self._one.milp
            write_mps(milp, path, *milp.bounds_for(self._one.initial_state(st, tg)))
            return res
        tpl = self._template(self.n)
        red, cols = tpl.reduced(prune(st, self.params))
        flb, fub = tpl.model.milp.bounds_for(tpl.model.initial_state(st, tg))
        write_mps(red, path, flb[cols], fub[cols])
        return res


_INT_TOL = 1e-6


class RelaxedLP:
    """The one-sided template of one size as a persistent continuous HiGHS LP."""

    def __init__(self, tpl: FastTemplate, params: MPCParams):
        self.tpl, self.params = tpl, params
        m = tpl.model.milp
        self.m = m
        self._time_limit = params.control.time_limit
        self._h = persistent_model(m, time_limit_s=self._time_limit, mip_rel_gap=0.0, relax=True)
        self._bin = np.flatnonzero(m.integrality).astype(np.int32)
        if not np.array_equal(self._bin, np.sort(m.d_cols.ravel())):  # step by step, for the branching
            raise AssertionError("the binaries of the template must be its d_cols, laid out by step")
        self._pos = np.full(m.n_cols, -1, dtype=np.int64)
        self._pos[self._bin] = np.arange(len(self._bin))
        # where each com / colg / col binary sits among the binaries (the masks of a Pruning, raveled)
        self._at = {name: self._pos[getattr(tpl, name).ravel()] for name in ("com_cols", "colg_cols", "col_cols")}
        self._x0 = m.x_cols[0].astype(np.int32)
        self._sum_rows = tpl.sum_rows.ravel().astype(np.int32)
        self._sum_ub = m.row_ub[self._sum_rows].astype(float)
        self._bin_lb, self._bin_ub = m.col_lb[self._bin].astype(float), m.col_ub[self._bin].astype(float)
        self._coef = [(int(r), int(c)) for r, c in zip(tpl.com_rows.ravel(), tpl.com_cols.ravel())]
        self._coef += [(int(r), int(c)) for r, c in zip(tpl.colg_rows.ravel(), tpl.colg_cols.ravel())]
        # the model's own values of those coefficients, read through the template's index into A.data
        self._coef_now = np.concatenate([tpl.A.data[tpl.com_pos].ravel(), tpl.A.data[tpl.colg_pos].ravel()])

    def setup(self, x0: np.ndarray, pr: Pruning) -> tuple[np.ndarray, np.ndarray]:
        """Load one step: x^0, fixed binaries, tight Big-M, eq. 12 rows; returns the
        binaries' bounds (lb, ub over ``self._bin``)."""
        p, tpl, h = self.params.control, self.tpl, self._h
        h.change_col_bounds(self._x0, x0, x0)
        # every coefficient follows the reach bounds (valid for fixed binaries too); only
        # those that differ from the model's are passed (most stay 0 or -eps step after step)
        vals = np.concatenate([-np.maximum(pr.U - p.d_com_face, 0.0).ravel(),
                               (np.minimum(pr.L - p.d_col_at_steps, 0.0) - p.eps).ravel()])
        for i in np.flatnonzero(vals != self._coef_now):
            r, c = self._coef[i]
            h.change_coeff(r, c, float(vals[i]))
        self._coef_now = vals
        # the binaries' bounds: free (0, 1) where kept, fixed to 1 where forced, else fixed to 0;
        # every colg binary is fixed to 1 unless kept
        at, nb = self._at, len(self._bin)
        lb, ub = np.empty(nb), np.empty(nb)
        lb[at["com_cols"]] = pr.com_one.ravel()
        ub[at["com_cols"]] = (pr.com_keep | pr.com_one).ravel()
        lb[at["colg_cols"]] = ~pr.colg_keep.ravel()
        ub[at["colg_cols"]] = 1.0
        lb[at["col_cols"]] = pr.col_one.ravel()
        ub[at["col_cols"]] = (pr.col_keep | pr.col_one).ravel()
        maybe = (pr.col_keep | pr.col_one).ravel()
        # eq. 12 only where a collision is possible (elsewhere all b^gamma = 1, b_col = 0)
        rub = np.where(maybe, p.n_gamma - 1.0, np.inf)
        diff = np.flatnonzero(rub != self._sum_ub)  # only what changed: a bound change costs HiGHS
        if diff.size:
            h.change_row_bounds(self._sum_rows[diff], np.full(len(diff), -np.inf), rub[diff])
            self._sum_ub = rub
        return lb, ub

    def run(self, lb: np.ndarray, ub: np.ndarray) -> tuple[str, float, np.ndarray | None]:
        """Solve the relaxation with the binaries' bounds ``lb``/``ub``."""
        h = self._h
        diff = np.flatnonzero((lb != self._bin_lb) | (ub != self._bin_ub))
        if diff.size:
            h.change_col_bounds(self._bin[diff], lb[diff], ub[diff])
            self._bin_lb, self._bin_ub = lb.copy(), ub.copy()
        h.run(self._time_limit)
        status = h.status()
        if status != "optimal":
            return status, float("nan"), None
        return status, h.objective(), h.solution()

    def heuristic(self, x: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Binary bounds of one integral guess from a relaxed solution ``x``: every possible
        collision avoided along the direction in which the relaxed plan separates the pair
        most, every fractional communication binary rounded up (always admissible)."""
        tpl, pos = self.tpl, self._pos
        lbh, ubh = lb.copy(), ub.copy()
        xs = x[tpl.model.milp.x_cols]                           # (N+1, nx)
        s, c = directions(self.params.control.n_gamma)
        free = ub > lb
        for k, q in zip(*np.nonzero(tpl.col_cols >= 0)):
            jc = pos[tpl.col_cols[k, q]]
            cols = pos[tpl.colg_cols[k, q]]
            if not free[jc] and not np.any(free[cols]):
                continue
            i, j = pairs(self.tpl.n)[q]
            w = xs[k, 4 * i:4 * i + 2] - xs[k, 4 * j:4 * j + 2]
            proj = np.where(free[cols], w[0] * s + w[1] * c, -np.inf)
            if free[jc] and np.isfinite(proj.max()):
                g = int(np.argmax(proj))
                lbh[cols[free[cols]]] = ubh[cols[free[cols]]] = 1.0
                lbh[cols[g]] = ubh[cols[g]] = 0.0
                lbh[jc] = ubh[jc] = 0.0
        rest = (ubh > lbh)
        val = np.ceil(x[self._bin] - _INT_TOL).clip(0, 1)
        lbh[rest] = ubh[rest] = val[rest]
        return lbh, ubh

    def branch_and_bound(self, lb0: np.ndarray, ub0: np.ndarray, deadline: float,
                         max_nodes: int = 400) -> tuple[str, float, np.ndarray | None, int]:
        """Depth-first LP branch and bound over the free binaries, with an incumbent from
        :meth:`heuristic` after the root; a node is skipped unsolved when its parent's
        bound cannot beat the incumbent.

        Returns (status, objective, x, nodes); status "optimal", "infeasible",
        "node_limit" or "time_limit" (the last two with the incumbent, if any).
        """
        gap = self.params.control.mip_rel_gap
        best, best_x, nodes = np.inf, None, 0
        stack = [(-np.inf, lb0, ub0)]
        while stack:
            if nodes >= max_nodes or time.perf_counter() > deadline:
                return ("node_limit" if nodes >= max_nodes else "time_limit"), best, best_x, nodes
            bound, lb, ub = stack.pop()
            if np.isfinite(best) and bound >= best - (1e-9 + gap * abs(best)):
                continue
            nodes += 1
            status, obj, x = self.run(lb, ub)
            if x is None:
                if status != "infeasible":
                    return f"lp {status}", best, best_x, nodes
                continue
            if np.isfinite(best) and obj >= best - (1e-9 + gap * abs(best)):
                continue
            b = x[self._bin]
            fractional = np.flatnonzero(np.abs(b - np.rint(b)) > _INT_TOL)
            if fractional.size == 0:
                best, best_x = obj, x
                continue
            # branch on the earliest prediction step's fractional binary (the binaries are laid
            # out step by step): fixing the first steps' conditions settles the later ones;
            # measured on 37 near-collision states: median 22 nodes against 30 for the most
            # fractional binary, at most 86 against 401 (the node limit)
            j = int(fractional[0])
            if nodes == 1:  # root: try the heuristic's guess for an early incumbent
                nodes += 1
                hs, hobj, hx = self.run(*self.heuristic(x, lb, ub))
                if hx is not None and hobj < best:
                    best, best_x = hobj, hx
            # the child with b = 1 is popped first (direction excluded / condition
            # violated); measured on near-collision steps it needs the fewest nodes
            for val in (0.0, 1.0):
                clb, cub = lb.copy(), ub.copy()
                clb[j] = cub[j] = val
                stack.append((obj, clb, cub))
        if best_x is None:
            return "infeasible", float("nan"), None, nodes
        return "optimal", best, best_x, nodes
