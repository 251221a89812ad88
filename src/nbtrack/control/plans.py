"""Communicated plans: collision-free and connected by construction for any team size (issue 17).

Each vehicle broadcasts its plan (its positions over the horizon and a braking tail to rest) through
the same lossy exchange as the samples; every vehicle keeps clear of the plans it holds and keeps its
own new plan close to its own last one. docs/control.md, "Safety by construction", states the rules
and the argument; in short, at step t vehicle i:

- knows every vehicle's state (the state channel the faults already assume) and holds, for every j,
  some plan ``P_j^s`` (stamp s <= t - 1, age a = t - s) that reached it;
- is *bound* when some vehicle is within ``R_h`` of it or a spanning-tree partner beyond ``R_th``;
  a bound vehicle solves its own LP with (i) compatibility ``|p_i^k - P_i^{t-1}(k)| <= delta_k`` at
  every instant, (ii) for every j within ``R_c``: if i holds j's plan of the last step, i keeps d / 2
  on its side of the plane through the midpoint of the two current plans (j does the same with the
  same plane), else ``|p_i^k - P_j^s(k)| >= d + S_k(a) + TOL``, or, for a plan older than ``A``
  steps, against j's whole reachable set, and (iii) for tree partners within d_com / 2 of that
  midpoint, else ``|p_i^k - P_j^s(k)| <= d_com - S_k(a) - TOL``; ``S_k(a) = sum_{m<a} delta_{k+m}``
  is how far j's plan can have moved since s;
- a free vehicle (nobody near) solves exactly today's problem (:class:`~nbtrack.control.mpc.DistributedMPC`);
- an infeasible or failed solve, or a plan that fails the exact re-check, follows the own
  communicated plan (shifted); it never raises.

A plan is the solve's N inputs plus a linear braking tail of K steps (``a = -v_N / (K T)``, inside the
acceleration polygon), so every plan ends at rest and is followed exactly by the fallback.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import minimum_spanning_tree

from ..errors import InputError
from ..plant import step as plant_step
from .backend import persistent_model, solve_once
from .cftoc import MILPArrays
from .mpc import DistributedMPC, SolveInfo, brake_input
from .params import MPCParams
from .subsystem import directions

#: m added to every margin of the plan rules against the solver's tolerances; a solved plan is
#: re-checked exactly (in floats) with half of it before it is flown
TOL = 1e-3
#: faces of the polygon P whose gauge ||w||_P = max_f (f . w) / cos(pi / 16) measures every plan
#: distance (compatibility, collision, tree links): |w| <= ||w||_P <= |w| / cos(pi / 16). One norm for
#: all rows, so a pair held exactly at its limit along a face can part again (no gap between the
#: norm of the drift and the norm of the margin)
#: the right-hand rule (:meth:`PlanCoordinator._cost`): weight of a metre aside, per q_z, and how far
#: beyond its margin a neighbour ahead (within 60 degrees of the target direction) counts as blocking, m
KEEP_RIGHT = 0.2
BLOCK_M = 20.0
FACES = 16
COS_F = math.cos(math.pi / FACES)


def gauge(w: np.ndarray) -> np.ndarray:
    """||w||_P of vectors ``w`` (..., 2), m: the 16-gon's gauge (>= the Euclidean norm)."""
    s, c = directions(FACES)
    w = np.asarray(w, dtype=float)
    return np.max(w[..., :1] * s + w[..., 1:2] * c, axis=-1) / COS_F


def tail_steps(params: MPCParams) -> int:
    """K: steps of the braking tail ``a = -v_N / (K T)``, the fewest with ``v_max / (K T) <= a_face``."""
    c = params.control
    return max(1, math.ceil(c.v_max / (c.sample_time * c.a_face) - 1e-12))


def active(params: MPCParams, n_vehicles: int) -> bool:
    """Whether a team of ``n_vehicles`` flies with communicated plans (``control.plans``)."""
    mode = params.control.plans
    return mode == "on" or (mode == "auto" and n_vehicles > params.control.n_max)


@dataclass(frozen=True)
class PlanRules:
    """The constants of the rules (m, steps); docs/control.md gives their derivation."""

    N: int
    K: int
    T: float
    deltas: np.ndarray   # (L,) delta_k, k = 1..L
    d: float             # the collision distance at the steps in ||.||_P: d_col_at_steps / cos(pi/16)
    d_com: float         # the tree links' limit in ||.||_P (<= d_com Euclidean)
    A: int
    rho: float           # most any plan moves from the current position: L v_max T
    R_c: float           # a pair farther apart cannot come within d
    R_h: float           # within this a vehicle is bound (compatibility on)
    R_t: float           # a tree link closer than this cannot exceed d_com
    R_th: float          # a tree link beyond this binds both ends
    R_a: float           # a link may join the tree at a hand-over only when its ends are this close

    @property
    def L(self) -> int:
        return self.N + self.K

    @classmethod
    def of(cls, params: MPCParams) -> "PlanRules":
        c = params.control
        N, K, T = c.horizon, tail_steps(params), c.sample_time
        k = np.arange(1, N + K + 1, dtype=float)
        # delta_k <= half of what a vehicle at rest can move in k steps (a_face (kT)^2 / 2), so a pair
        # held exactly at d can still part: both may move delta_k away from the other's old plan
        deltas = np.minimum(c.plan_delta, 0.25 * c.a_face * T * T * k * k)
        rho = (N + K) * c.v_max * T
        d = c.d_col_at_steps / COS_F   # ||w||_P >= d  =>  |w| >= d_col_at_steps
        A = c.plan_max_age
        R_c = 2 * rho + d + TOL     # farther apart, two plans are >= d + TOL apart (Euclidean, so in ||.||_P)
        R_h = R_c + 2 * c.v_max * T * (A - 1)
        d_com = c.d_com                             # ||w||_P <= d_com  =>  |w| <= d_com
        R_t = (d_com - A * c.plan_delta - TOL) * COS_F - 2 * rho
        R_th = R_t - 2 * c.v_max * T * (A - 1)
        if R_th <= R_h:
            raise InputError("control.d_com", c.d_com, f"> {R_h + 2 * rho + A * c.plan_delta + 2 * c.v_max * T * A:.6g} m "
                             "for communicated plans (control.plans): the tree links' zone must lie beyond the "
                             "collision zone (or smaller plan_delta, plan_max_age, horizon)")
        R_a = R_th - 2 * c.v_max * T   # so its rows start >= A steps after it joined (docs/control.md)
        return cls(N, K, T, deltas, d, d_com, A, rho, R_c, R_h, R_t, R_th, R_a)

    def drift(self, age: int) -> np.ndarray:
        """S_k(age) (L,): how far a plan ``age`` steps old can be from its sender's current plan at
        instant k of the current plan: ``sum_{m=0}^{age-1} delta_{min(k+m, L)}``."""
        L = self.L
        idx = np.minimum(np.arange(L)[:, None] + np.arange(max(age, 0))[None, :], L - 1)
        return self.deltas[idx].sum(axis=1)


def extend(state: np.ndarray, inputs: np.ndarray, rules: PlanRules) -> tuple[np.ndarray, np.ndarray]:
    """The plan flown from ``state`` (4,) by ``inputs`` (N', 2) and the braking tail: its inputs
    (N' + K, 2) and positions (N' + K, 2) at the instants after each input (the double integrator of
    :func:`nbtrack.plant.step`, so the fallback that applies these inputs flies exactly these positions)."""
    st = np.asarray(state, dtype=float).reshape(1, 4)
    us, pos = [], []
    for u in np.asarray(inputs, dtype=float).reshape(-1, 2):
        st = plant_step(st, u, rules.T)
        us.append(u.copy())
        pos.append(st[0, :2].copy())
    brake = -st[0, 2:] / (rules.K * rules.T)
    for _ in range(rules.K):
        st = plant_step(st, brake, rules.T)
        us.append(brake.copy())
        pos.append(st[0, :2].copy())
    return np.array(us), np.array(pos)


def spanning_tree(starts: np.ndarray) -> list[tuple[int, int]]:
    """The agreed tree: the Euclidean minimum spanning tree of the start positions (every vehicle
    knows them from the mission plan), links ``(i, j)`` with i < j."""
    p = np.asarray(starts, dtype=float).reshape(-1, 2)
    if len(p) < 2:
        return []
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    mst = minimum_spanning_tree(sp.csr_array(np.where(d > 0, d, 1e-9) * (1 - np.eye(len(p))))).tocoo()
    return sorted((int(min(i, j)), int(max(i, j))) for i, j in zip(mst.row, mst.col))


def hand_over(tree, positions: np.ndarray, alive: np.ndarray, R_a: float) -> list[tuple[int, int]]:
    """The agreed tree after a hand-over (docs/control.md, 'Link hand-over'): the minimum spanning
    forest of the live vehicles over the links of ``tree`` between live vehicles (kept, whatever their
    length) and the pairs closer than ``R_a`` (new links, which need no rows yet), links ``(i, j)``
    with i < j. ``positions`` (n, 2), m, known to every vehicle (the state channel); every vehicle
    computes the same tree. If ``tree`` spans the live vehicles so does the result."""
    p = np.asarray(positions, dtype=float).reshape(-1, 2)
    alive = np.asarray(alive, dtype=bool)
    q = np.where(alive[:, None], p, 0.0)
    d = np.hypot(*(q[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
    ok = (d < R_a) & alive[:, None] & alive[None, :]
    for i, j in tree:
        if alive[i] and alive[j]:
            ok[i, j] = ok[j, i] = True
    ok = np.triu(ok, k=1)
    mst = minimum_spanning_tree(sp.csr_array(np.where(ok, np.maximum(d, 1e-9), 0.0))).tocoo()
    return sorted((int(min(i, j)), int(max(i, j))) for i, j in zip(mst.row, mst.col))


def start_warnings(params: MPCParams, starts: np.ndarray) -> list[str]:
    """The base case of the guarantee (docs/control.md): the start plans (at rest at the starts) keep
    every pair >= d_col_at_steps apart and every tree link within d_com; a warning for each that fails."""
    p = np.asarray(starts, dtype=float).reshape(-1, 2)
    c, out = params.control, []
    d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
    iu = np.triu_indices(len(p), k=1)
    close = d[iu] < c.d_col_at_steps
    if close.any():
        k = int(np.argmin(d[iu]))
        out.append(f"{int(close.sum())} pairs start closer than {c.d_col_at_steps:.4g} m (d_col with its between-steps "
                   f"margin; the closest: vehicles {iu[0][k]} and {iu[1][k]}, {d[iu][k]:.4g} m): communicated plans "
                   "guarantee d_col only for pairs that start apart")
    # a tree link's rows hold the plans within d_com - TOL in ||.||_P (>= the Euclidean distance; up to
    # 1 / cos(pi / 16) more along a face normal): a longer start link makes its ends' rows infeasible for ever
    far = [(i, j) for i, j in spanning_tree(p) if gauge(p[i] - p[j]) > c.d_com - TOL]
    if far:
        out.append(f"{len(far)} links of the start positions' spanning tree are longer than control.d_com = {c.d_com:g} m "
                   f"in the plans' 16-gon norm (e.g. vehicles {far[0][0]} and {far[0][1]}, {d[far[0]]:.6g} m): "
                   "connectivity is not guaranteed")
    return out


class PlanBook:
    """Which plan of each vehicle each vehicle holds: ``held[i, j]`` is the stamp (the step it was made
    at; -1 the start at rest) of j's plan that i holds; ``versions[j][s]`` its positions (L, 2) at
    the instants s + 1 .. s + L (at rest afterwards)."""

    def __init__(self, starts: np.ndarray, L: int):
        p = np.asarray(starts, dtype=float).reshape(-1, 2)
        self.n, self.L = len(p), int(L)
        self.held = np.full((self.n, self.n), -1, dtype=np.int64)
        self.versions: list[dict[int, np.ndarray]] = [{-1: np.repeat(p[j][None], L, axis=0)} for j in range(self.n)]

    def at(self, i: int, j: int, t: int) -> tuple[np.ndarray, int]:
        """j's plan as i holds it, at the instants t + 1 .. t + L (L, 2), and its stamp."""
        s = int(self.held[i, j])
        idx = np.clip(t + np.arange(self.L) - s, 0, self.L - 1)
        return self.versions[j][s][idx], s

    def stack(self, i: int, js, t: int) -> tuple[np.ndarray, np.ndarray]:
        """The plans of the vehicles ``js`` (m,) as i holds them, at the instants t + 1 .. t + L
        (m, L, 2), and their stamps (m,)."""
        js = np.asarray(js, dtype=np.int64)
        s = self.held[i, js]
        if not len(js):
            return np.zeros((0, self.L, 2)), s
        plans = np.stack([self.versions[j][sj] for j, sj in zip(js.tolist(), s.tolist())])
        idx = np.clip(t + np.arange(self.L)[None, :] - s[:, None], 0, self.L - 1)
        return plans[np.arange(len(js))[:, None], idx], s

    def publish(self, j: int, stamp: int, positions: np.ndarray) -> None:
        """j's new plan (positions at stamp + 1 .. stamp + L); j holds it at once."""
        self.versions[j][int(stamp)] = np.asarray(positions, dtype=float).reshape(self.L, 2).copy()
        self.held[j, j] = int(stamp)

    def deliver(self, components) -> None:
        """Every member of each component (of the links that carried this step's messages) gets, for
        every vehicle, the newest plan any member holds (multi-hop relay, as the samples)."""
        for comp in components:
            if len(comp) > 1:
                c = np.asarray(comp)
                self.held[c] = self.held[c].max(axis=0)[None, :]
        for j in range(self.n):  # forget versions nobody holds
            keep = set(self.held[:, j].tolist())
            for s in [s for s in self.versions[j] if s not in keep]:
                del self.versions[j][s]

    def state_dict(self) -> dict:
        return {"held": self.held.copy(),
                "versions": [{"stamps": np.array(sorted(v), dtype=np.int64),
                              "positions": np.array([v[s] for s in sorted(v)])} for v in self.versions]}

    def load_state(self, d: dict) -> None:
        held = np.asarray(d["held"])
        if held.shape != (self.n, self.n):
            raise InputError("plans.held", held.shape, f"({self.n}, {self.n})")
        self.held = held.astype(np.int64).copy()
        self.versions = [{int(s): np.asarray(p, dtype=float).reshape(self.L, 2).copy()
                          for s, p in zip(np.asarray(v["stamps"]).ravel(), np.asarray(v["positions"]))}
                         for v in d["versions"]]


@dataclass
class Keeps:
    """Every neighbour's rows of one bound step, batched over M keeps at the instants k = 1..L, m.

    ``outside[m]``: keep ``||p^k - centre||_P >= bound`` as one half-plane ``normal . (p^k - centre) >=
    cos(pi/16) bound`` (``normal``: the pair's shared face for a fresh pair, rule 3a; else the face that
    separates the own last plan most, rule 3b); else ``||p^k - centre||_P <= bound`` on every face (a
    tree link). ``limit``: what the exact re-check demands; ``shared[m]``: a fresh pair's rows (the plane
    re-checked as that half-plane, the others in ||.||_P). ``ahead`` (M, 2) and ``contact`` (M,): where
    the neighbour is at the first instant and the gauge distance that counts as contact (the right-hand
    rule)."""

    vehicle: np.ndarray   # (M,)
    centre: np.ndarray    # (M, L, 2)
    bound: np.ndarray     # (M, L)
    limit: np.ndarray     # (M, L)
    outside: np.ndarray   # (M,) bool
    shared: np.ndarray    # (M,) bool
    normal: np.ndarray    # (M, L, 2); zeros for tree links
    ahead: np.ndarray     # (M, 2)
    contact: np.ndarray   # (M,)

    def __len__(self) -> int:
        return len(self.vehicle)

    @classmethod
    def of(cls, vehicle, centre, bound, limit, outside: bool, shared: bool, normal=None, ahead=None, contact=None):
        """M keeps of one kind; ``centre`` (M, L, 2), ``bound``/``limit`` broadcast to (M, L)."""
        centre = np.asarray(centre, dtype=float)
        M, L = centre.shape[:2]
        full = lambda a: np.broadcast_to(np.asarray(a, dtype=float), (M, L)).copy()
        return cls(np.asarray(vehicle, dtype=np.int64).reshape(M), centre, full(bound), full(limit),
                   np.full(M, outside), np.full(M, shared),
                   np.zeros((M, L, 2)) if normal is None else np.asarray(normal, dtype=float),
                   centre[:, 0].copy() if ahead is None else np.asarray(ahead, dtype=float).reshape(M, 2),
                   np.zeros(M) if contact is None else np.broadcast_to(np.asarray(contact, dtype=float), (M,)).copy())

    @classmethod
    def join(cls, parts: list["Keeps"], L: int) -> "Keeps":
        """The keeps of ``parts`` in the order of their vehicles (each vehicle's collision keep before its
        tree link), the order of the LP's rows."""
        parts = [k for k in parts if len(k)]
        if not parts:
            return cls(np.zeros(0, dtype=np.int64), np.zeros((0, L, 2)), np.zeros((0, L)), np.zeros((0, L)),
                       np.zeros(0, dtype=bool), np.zeros(0, dtype=bool), np.zeros((0, L, 2)), np.zeros((0, 2)),
                       np.zeros(0))
        cat = {f: np.concatenate([getattr(k, f) for k in parts]) for f in cls.__dataclass_fields__}
        order = np.lexsort((~cat["outside"], cat["vehicle"]))
        return cls(**{f: a[order] for f, a in cat.items()})

    def take(self, mask) -> "Keeps":
        return Keeps(**{f: getattr(self, f)[mask] for f in self.__dataclass_fields__})


class PlanCoordinator:
    """The team's communicated plans and the rules each vehicle's controller follows with them.

    ``mpc``: the team's :class:`DistributedMPC` (today's solve for free vehicles, the fallback);
    ``starts`` (n, 2): the start positions (the initial plans at rest and the agreed tree).
    """

    def __init__(self, mpc: DistributedMPC, starts: np.ndarray):
        self.mpc, self.params = mpc, mpc.params
        self.rules = PlanRules.of(self.params)
        starts = np.asarray(starts, dtype=float).reshape(-1, 2)
        self.n = len(starts)
        self.book = PlanBook(starts, self.rules.L)
        self.tree = spanning_tree(starts)
        self.k = 0
        self.lost_at = np.full(self.n, -1, dtype=np.int64)
        self.counts = {"bound_steps": 0, "plan_fallbacks": 0, "reach_set_rows": 0}
        if self.params.control.plan_retree:   # link hand-over (docs/control.md); else the start tree for ever
            self.counts.update(tree_hand_overs=0, tree_links_added=0, tree_split_steps=0)
        one = mpc.models.model(1)
        self._one = one
        s, c = directions(FACES)
        self._dirs = np.column_stack([s, c])
        self._pos_map = self._positions_map()
        self._base: MILPArrays | None = None
        self._lps: dict[int, BoundLP] = {}  # each vehicle's persistent LP (dropped at cold starts)
        s, c = directions(self.params.control.n_gamma)
        self._gdirs = np.column_stack([s, c])
        # rows e_gamma . p^k (k = N..L) of the tail's target distances, (L-N+1, n_gamma, n_cols)
        self._tail_dist = np.einsum("gd,kdc->kgc", self._gdirs, self._pos_map[self.rules.N - 1:])

    # --- one step of the team ----------------------------------------------------------------------
    def fly(self, states: np.ndarray, seen: np.ndarray, targets: np.ndarray,
            alive: np.ndarray) -> tuple[np.ndarray, list]:
        """Every live vehicle's input (n, 2) and ``(vehicle, SolveInfo)``; then the new plans are published
        (all after the solves, so each vehicle of this step used the plans of the steps before)."""
        t = self.k
        lost_now = (~alive) & (self.lost_at < 0)
        self.lost_at[lost_now] = t
        self._hand_over(seen, alive, t, bool(lost_now.any()))
        inputs, solves, new = np.zeros((self.n, 2)), [], {}
        for v in np.flatnonzero(alive):
            inputs[v], info, new[int(v)] = self.control(int(v), states, seen, targets, alive, t)
            solves.append((int(v), info))
        for v, pos in new.items():
            self.book.publish(v, t, pos)
        self.k += 1
        return inputs, solves

    def _hand_over(self, seen: np.ndarray, alive: np.ndarray, t: int, lost_now: bool) -> None:
        """Link hand-over at the agreed epochs (every ``plan_retree`` steps), at a loss, and at every
        step while the tree does not span the live vehicles (a loss it could not yet repair). Every
        vehicle computes the same tree from the same states, before any solve of step t."""
        E = self.params.control.plan_retree
        live = int(np.count_nonzero(alive))
        split = len([1 for i, j in self.tree if alive[i] and alive[j]]) < live - 1
        if not E or not (lost_now or split or (t > 0 and t % E == 0)):
            return
        new = hand_over(self.tree, seen[:, :2], alive, self.rules.R_a)
        if new != self.tree:
            self.counts["tree_hand_overs"] += 1
            self.counts["tree_links_added"] += len(set(new) - set(self.tree))
            self.tree = new
        if len(new) < live - 1:
            self.counts["tree_split_steps"] += 1

    def deliver(self, components) -> None:
        """This step's message exchange (see :meth:`PlanBook.deliver`)."""
        self.book.deliver(components)

    def control(self, v: int, states, seen, targets, alive, t: int):
        """Vehicle ``v``'s input, SolveInfo and its new communicated plan (L, 2)."""
        x = np.asarray(states[v], dtype=float)
        dist = np.hypot(seen[:, 0] - x[0], seen[:, 1] - x[1])
        for j in np.flatnonzero(~alive):  # a lost vehicle: where its last plan (at rest) holds it
            dist[j] = float(np.hypot(*(self.book.at(v, int(j), t)[0][0] - x[:2])))
        others = alive.copy()
        others[v] = False
        partners = [j if i == v else i for i, j in self.tree if v in (i, j)]
        partners = [j for j in partners if alive[j]]
        others[~alive] = True
        others[v] = False
        bound = bool(np.any(dist[others] <= self.rules.R_h)) or any(dist[j] >= self.rules.R_th for j in partners)
        ctrl = self.mpc.controller(v)
        if not bound:
            u, info = self.mpc.control(v, seen, targets)
            return u, info, self._after(v, x, ctrl, info, t)
        self.counts["bound_steps"] += 1
        t0 = time.perf_counter()
        own, _ = self.book.at(v, v, t)
        keeps = self._keeps(v, own, seen, dist, alive, partners, t)
        status, inputs, obj = self._solve(v, x, np.asarray(targets[v], dtype=float), own, keeps)
        if inputs is not None:
            ext, pos = extend(x, inputs, self.rules)
            if self._check(pos, own, keeps):
                ctrl._plan, ctrl._age = ext, 0
                return ext[0].copy(), SolveInfo(status, obj, time.perf_counter() - t0, False, None, 1, 0, (v,)), pos
            status = f"{status}, re-check failed"
        self.counts["plan_fallbacks"] += 1
        u, reason = ctrl._fallback(x[2:], status)
        info = SolveInfo(status, float("nan"), time.perf_counter() - t0, True, reason, 1, 0, (v,))
        return u, info, self._shifted(v, x, ctrl, u, t)

    def _after(self, v: int, x: np.ndarray, ctrl, info: SolveInfo, t: int) -> np.ndarray:
        """A free vehicle's communicated plan after today's step: the solve's inputs and the tail."""
        if not info.fallback and ctrl._plan is not None:
            ext, pos = extend(x, ctrl._plan[: self.rules.N], self.rules)
            ctrl._plan, ctrl._age = ext, 0
            return pos
        return self._shifted(v, x, ctrl, None, t)

    def _shifted(self, v: int, x: np.ndarray, ctrl, u, t: int) -> np.ndarray:
        """The communicated plan after a fallback: the own last plan (shifted), which the fallback flies;
        if the fallback had to brake instead, the braking flight from here."""
        own, _ = self.book.at(v, v, t)
        if ctrl._plan is not None:
            return own
        # braking (no admissible plan left): communicate what is flown now, braking on
        u = np.zeros(2) if u is None else np.asarray(u, dtype=float)
        us, st = [u], plant_step(x[None], u, self.rules.T)
        for _ in range(self.rules.N - 1):
            us.append(brake_input(st[0, 2:], self.params))
            st = plant_step(st, us[-1], self.rules.T)
        ext, pos = extend(x, np.array(us), self.rules)
        ctrl._plan, ctrl._age = ext, 0
        return pos

    # --- the rows -------------------------------------------------------------------------------------
    def _keeps(self, v: int, own: np.ndarray, seen, dist, alive, partners, t: int) -> Keeps:
        """v's keeps at step t against every vehicle within R_c and every far tree partner; ``own``
        (L, 2): v's own last plan at the instants t + 1 .. t + L."""
        r = self.rules
        near_all = dist <= r.R_c
        near_all[v] = False
        links = {j for j in partners if dist[j] >= r.R_t}
        js = np.array(sorted(set(np.flatnonzero(near_all).tolist()) | links), dtype=np.int64)
        plans, stamps = self.book.stack(v, js, t)
        near, tree, lost = near_all[js], np.isin(js, list(links)), ~alive[js]
        fresh = (stamps == t - 1) & ~lost   # both current plans known: the pair's shared plane and midpoint
        parts = self._pair_keeps(v, js[fresh], own, plans[fresh], near[fresh], tree[fresh])
        for m in np.flatnonzero(~fresh):
            parts += self._stale_keeps(int(js[m]), own, plans[m], int(stamps[m]), bool(lost[m]), seen,
                                       bool(near[m]), bool(tree[m]), t)
        return Keeps.join(parts, r.L)

    def _stale_keeps(self, j: int, own, plan, s: int, lost: bool, seen, near: bool, tree: bool, t: int) -> list[Keeps]:
        """Rules 3b/4b: j's plan of stamp s, with the drift it may have had since (a lost vehicle never
        replans again: its last plan with the drift it had time for), or j's reachable set when too old."""
        r = self.rules
        age = int(np.clip(self.lost_at[j] - s, 1, r.A)) if lost else t - s
        if age <= r.A:
            centre, spread = plan, r.drift(age)
        else:  # too old: j's whole reachable set from its current state
            centre, spread = self._reach(np.asarray(seen[j], dtype=float))
            self.counts["reach_set_rows"] += 1
        out = []
        if near:
            bound = r.d + spread + TOL
            normal = self._dirs[np.argmax((own - centre) @ self._dirs.T, axis=1)]
            out.append(Keeps.of([j], centre[None], bound, bound - 0.5 * TOL, True, False, normal[None],
                                contact=bound[0]))
        if tree:
            bound = r.d_com - spread - TOL
            out.append(Keeps.of([j], centre[None], bound, bound + 0.5 * TOL, False, False))
        return out

    def _pair_keeps(self, v: int, js, own: np.ndarray, plans: np.ndarray, near, tree) -> list[Keeps]:
        """Rules 3a/4a (docs/control.md) for the vehicles ``js`` (m,) whose plans of the last step v holds,
        ``plans`` (m, L, 2): both ends of each pair know the same two current plans. Collision: each end
        keeps ``d / 2 + TOL / 2`` on its side of the plane through their midpoint, normal to the face that
        separates them most (computed elementwise in the pair's index order, so both ends use the same
        plane with opposite normals), or as much as its own last plan has if that is less (never below
        ``d / 2 + TOL / 4``, the pair being >= d + TOL / 2 apart): so the shifted plan stays feasible.
        Tree link: each end within ``d_com / 2 - TOL / 2`` of the midpoint, or as far as its own last plan is."""
        r = self.rules
        js, near, tree = np.asarray(js, dtype=np.int64), np.asarray(near, dtype=bool), np.asarray(tree, dtype=bool)
        first = (v < js)[:, None, None]
        w = np.where(first, own[None] - plans, plans - own[None])          # lo - hi, the same bits at both ends
        s, c = directions(FACES)
        g = np.argmax(w[..., :1] * s + w[..., 1:] * c, axis=-1)            # (m, L)
        mid = 0.5 * (own[None] + plans)
        normal = self._dirs[g] * np.where(first, 1.0, -1.0)
        out = []
        # a row never asks more than the own last plan has (half the pair's gap), so that plan stays
        # feasible exactly; the re-check holds every flown plan to the pair's claim (half of d + TOL / 2)
        if near.any():
            have = np.einsum("mkd,mkd->mk", normal[near], own[None] - mid[near]) / COS_F
            out.append(Keeps.of(js[near], mid[near], np.minimum(0.5 * (r.d + TOL), have), 0.5 * r.d + 0.25 * TOL,
                                True, True, normal[near], plans[near, 0], r.d + 0.5 * TOL))
        if tree.any():
            out.append(Keeps.of(js[tree], mid[tree], np.maximum(0.5 * (r.d_com - TOL), gauge(own[None] - mid[tree])),
                                0.5 * r.d_com - 0.25 * TOL, False, True, ahead=plans[tree, 0]))
        return out

    def _reach(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (L, 2) and radii (L,) of discs holding every position the vehicle can reach at the
        instants 1..L: the smaller of the acceleration disc (x + kTv, a_max (kT)^2 / 2) and the speed
        disc (x, k T v_max)."""
        c, r = self.params.control, self.rules
        k = np.arange(1, r.L + 1, dtype=float)[:, None]
        acc_c = state[:2] + k * r.T * state[2:]
        acc_r = 0.5 * c.a_max * (k[:, 0] * r.T) ** 2
        spd_r = k[:, 0] * r.T * c.v_max
        use_acc = acc_r <= spd_r
        centre = np.where(use_acc[:, None], acc_c, state[:2][None])
        return centre, np.where(use_acc, acc_r, spd_r) / COS_F + 1e-9   # radius in ||.||_P

    def _positions_map(self) -> np.ndarray:
        """(L, 2, n_cols): the own LP's columns -> p^k, k = 1..L (the tail's through p_N and v_N:
        ``p^{N+m} = p_N + T (m - m^2 / (2K)) v_N``)."""
        r, m = self.rules, self._one.milp
        M = np.zeros((r.L, 2, m.n_cols))
        xc = m.x_cols
        for k in range(1, r.L + 1):
            kk = min(k, r.N)
            M[k - 1, 0, xc[kk, 0]] = M[k - 1, 1, xc[kk, 1]] = 1.0
            if k > r.N:
                mm = k - r.N
                g = r.T * (mm - mm * mm / (2.0 * r.K))
                M[k - 1, 0, xc[r.N, 2]] = M[k - 1, 1, xc[r.N, 3]] = g
        return M

    def _rows(self, x, keeps: Keeps):
        """The plan rows of one step beyond compatibility, in the keeps' order (and by instant within a
        keep): instants k (0-based), directions (R, 2), lower, upper; every row ``lower <= f . p^k <=
        upper``. Rows every reachable position meets are left out."""
        F = self._dirs
        oc, orad = self._reach(x)  # the own reachable discs (radius in ||.||_P), to skip idle rows
        slack = orad * COS_F
        parts = []   # (keep index, k, dirs, lower, upper)
        out = np.flatnonzero(keeps.outside)
        if out.size:  # one half-plane per instant: normal . p >= cos(pi/16) bound + normal . c
            nrm, b = keeps.normal[out], keeps.bound[out] * COS_F
            cn = np.einsum("mkd,mkd->mk", nrm, keeps.centre[out])
            m, k = np.nonzero(np.einsum("mkd,kd->mk", nrm, oc) - cn - slack < b)
            parts.append((out[m], k, nrm[m, k], b[m, k] + cn[m, k], np.full(len(k), np.inf)))
        for m in np.flatnonzero(~keeps.outside):  # ||p - c||_P <= bound: every face
            centre, b = keeps.centre[m], keeps.bound[m] * COS_F
            k, f = np.nonzero((oc - centre) @ F.T + slack[:, None] > b[:, None])
            parts.append((np.full(len(k), m), k, F[f], np.full(len(k), -np.inf), b[k] + (centre @ F.T)[k, f]))
        if not parts:
            return np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.zeros(0), np.zeros(0)
        idx, ks, dirs, lo, up = (np.concatenate(a) for a in zip(*parts))
        order = np.argsort(idx, kind="stable")
        return ks[order], dirs[order], lo[order], up[order]

    def _template(self) -> MILPArrays:
        """The own LP with the rows every bound step has: compatibility (L x 16, right-hand sides per
        step) and the tail's target distances (new columns z_N..z_L: eq. 13 stops at N - 1; with
        compatibility a plan's end moves at most delta_L a step, and without a cost on it the plan's
        end drifts wherever the first instants pull it)."""
        if self._base is None:
            c, r, m = self.params.control, self.rules, self._one.milp
            nt = r.L - r.N + 1
            compat = (self._dirs @ self._pos_map).reshape(-1, m.n_cols)
            tail = np.hstack([self._tail_dist.reshape(-1, m.n_cols), -np.kron(np.eye(nt), np.ones((c.n_gamma, 1)))])
            A = sp.vstack([sp.hstack([m.A, sp.csr_array((m.n_rows, nt))]),
                           sp.csr_array(np.hstack([compat, np.zeros((len(compat), nt))])), sp.csr_array(tail)])
            self._base = replace(
                m, A=sp.csc_array(A), row_groups={},
                row_lb=np.concatenate([m.row_lb, np.full(len(compat) + len(tail), -np.inf)]),
                row_ub=np.concatenate([m.row_ub, np.zeros(len(compat) + len(tail))]),
                c=np.concatenate([m.c, np.full(nt, c.q_z)]), col_lb=np.concatenate([m.col_lb, np.zeros(nt)]),
                col_ub=np.concatenate([m.col_ub, np.full(nt, np.inf)]),
                integrality=np.concatenate([m.integrality, np.zeros(nt, dtype=m.integrality.dtype)]))
        return self._base

    def _solve(self, v: int, x, target, own, keeps: Keeps):
        """The own LP with the plan rows; (status, inputs (N, 2) or None, objective). The inputs are the
        LP's vertex as solved, not rounded to :data:`~nbtrack.control.mpc.INPUT_QUANTUM`: a pair held at
        its plane sits on the row, and a rounded plan would land up to ~1e-4 m inside it, so the next
        step's shifted plan would miss the row and a vehicle pressed between two neighbours would fall
        back for ever (7 % of the vehicle-steps on stress_lattice24 over 5 min). Runs stay a function of
        their config and seed: the persistent LPs restart cold on the mission's cold-start schedule."""
        c, r, m = self.params.control, self.rules, self._one.milp
        if not np.all(np.isfinite(target)):
            return "no target", None, float("nan")
        tpl = self._template()
        x0 = self._one.initial_state(x[None], target[None])
        hi = np.concatenate([((own @ self._dirs.T) + r.deltas[:, None] * COS_F).ravel(),
                             np.tile(self._gdirs @ target, r.L - r.N + 1)])
        ks, dirs, lo, up = self._rows(x, keeps)
        cost = np.concatenate([self._cost(x, target, keeps), tpl.c[m.n_cols:]])
        if keeps.outside.all():  # the usual case: the vehicle's persistent LP
            lp = self._lps.get(v)
            if lp is None:
                lp = self._lps[v] = BoundLP(tpl, self._pos_map, self.n - 1, c.time_limit, m.n_rows)
            status, xs, obj = lp.solve(x0, hi, cost, ks, dirs, lo, up)
            if xs is None:
                return status, None, float("nan")
            u = xs[m.u_cols].reshape(r.N, 2)
            return (status, u, obj) if np.all(np.isfinite(u)) else (status, None, float("nan"))
        A = sp.csr_array(np.einsum("rd,rdc->rc", dirs, self._pos_map[ks]))
        A = sp.hstack([A, sp.csr_array((len(ks), tpl.n_cols - m.n_cols))])
        aug = replace(tpl, A=sp.csc_array(sp.vstack([tpl.A, A])), c=cost,
                      row_lb=np.concatenate([tpl.row_lb, lo]),
                      row_ub=np.concatenate([tpl.row_ub[: m.n_rows], hi, up]))
        res = solve_once(aug, *aug.bounds_for(x0), c.time_limit, c.mip_rel_gap)
        if not res.has_solution or res.x is None:
            return res.status, None, float("nan")
        u = res.x[m.u_cols].reshape(r.N, 2)
        if not np.all(np.isfinite(u)):
            return res.status, None, float("nan")
        return res.status, u, res.objective

    def _cost(self, x: np.ndarray, target: np.ndarray, keeps: Keeps) -> np.ndarray:
        """The own LP's cost (eq. 13 for one vehicle), plus the right-hand rule when a neighbour's plan
        blocks the way: ``-KEEP_RIGHT q_z sum_k r . p^k`` (r: the right of the direction to the target).
        Half-planes keep a pair on its sides, so a head-on pair would otherwise wait for ever (the
        target distance gains nothing from a step aside); moving right turns the pair's direction and
        with it the half-planes, so both pass on the right."""
        m, c = self._one.milp, self.params.control
        to = target - x[:2]
        dist = float(np.hypot(*to))
        w = keeps.ahead[keeps.outside] - x[:2]
        nw = np.hypot(w[:, 0], w[:, 1])
        blocked = dist > 0 and bool(np.any((nw < keeps.contact[keeps.outside] + BLOCK_M) & (w @ to > 0.5 * nw * dist)))
        if not blocked:
            return m.c
        right = np.array([to[1], -to[0]]) / dist
        cost = m.c.copy()
        cost -= KEEP_RIGHT * c.q_z * np.einsum("d,kdc->c", right, self._pos_map[: self.rules.N])
        return cost

    def _check(self, pos: np.ndarray, own: np.ndarray, keeps: Keeps) -> bool:
        """The flown plan ``pos`` (L, 2) meets every rule in floats (to each keep's ``limit``)."""
        if np.any(gauge(pos - own) > self.rules.deltas + 1e-6):
            return False
        diff = pos[None] - keeps.centre
        plane = keeps.shared & keeps.outside
        if np.any(np.einsum("mkd,mkd->mk", keeps.normal[plane], diff[plane]) < keeps.limit[plane] * COS_F):
            return False
        d, limit, outside = gauge(diff[~plane]), keeps.limit[~plane], keeps.outside[~plane]
        return not (np.any(d[outside] < limit[outside]) or np.any(d[~outside] > limit[~outside]))

    def cold_start(self) -> None:
        """Drop the persistent LPs (rebuilt cold on next use), as the controllers' solvers."""
        self._lps.clear()

    # --- checkpoints -----------------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {"k": int(self.k), "lost_at": self.lost_at.copy(), "book": self.book.state_dict(),
                "counts": {k: int(v) for k, v in self.counts.items()},
                "tree": np.array(self.tree, dtype=np.int64).reshape(-1, 2)}

    def load_state(self, d: dict) -> None:
        self.k = int(d["k"])
        self.lost_at = np.asarray(d["lost_at"]).astype(np.int64).copy()
        self.book.load_state(d["book"])
        self.counts = {k: int(v) for k, v in d["counts"].items()}
        if "tree" in d:  # checkpoints before the link hand-over keep the start tree
            self.tree = [(int(i), int(j)) for i, j in np.asarray(d["tree"]).reshape(-1, 2)]


class BoundLP:
    """One vehicle's persistent LP of its bound steps: the template (own LP, compatibility, tail
    distances) plus ``slots`` spare rows per instant for the collision rows; per step only x^0, the
    right-hand sides, the cost and the spare rows' coefficients and bounds change, and the dual
    simplex starts from the last basis (dropped at the mission's cold starts, so a run resumes bit for bit)."""

    def __init__(self, tpl: MILPArrays, pos_map: np.ndarray, slots: int, time_limit: float, n_base_rows: int):
        L, n_cols = pos_map.shape[0], tpl.n_cols
        self.L, self.slots, self.time_limit = L, max(int(slots), 1), float(time_limit)
        self._cols = [np.flatnonzero(np.any(pos_map[k] != 0, axis=0)) for k in range(L)]   # p^k's columns
        width = max(len(c) for c in self._cols)
        # per instant, p^k's columns (padded with column 0, coefficient 0) and f -> coefficients: f @ coef_map[k]
        self._cols_pad = np.array([np.pad(c, (0, width - len(c))) for c in self._cols], dtype=np.int64)
        self._coef_map = np.stack([np.pad(pos_map[k][:, c], ((0, 0), (0, width - len(c)))) for k, c in enumerate(self._cols)])
        self._n_cols_k = np.array([len(c) for c in self._cols])
        rows, cols = [], []
        first = tpl.n_rows
        for k in range(L):
            for q in range(self.slots):
                rows += [first + k * self.slots + q] * len(self._cols[k])
                cols += list(self._cols[k])
        spare = sp.csr_array((np.ones(len(rows)), (np.array(rows) - first, cols)), shape=(L * self.slots, n_cols))
        milp = replace(tpl, A=sp.csc_array(sp.vstack([tpl.A, spare])),
                       row_lb=np.concatenate([tpl.row_lb, np.full(L * self.slots, -np.inf)]),
                       row_ub=np.concatenate([tpl.row_ub, np.full(L * self.slots, np.inf)]))
        self._h = persistent_model(milp, time_limit_s=self.time_limit, mip_rel_gap=0.0)
        self._first = first
        self._var_rows = np.arange(n_base_rows, first, dtype=np.int32)   # compatibility + tail rows
        self._x0 = tpl.x_cols[0].astype(np.int32)
        self._cost = tpl.c.copy()
        self._used = np.zeros(0, dtype=np.int32)
        self._coef = np.full((L * self.slots, width), np.nan)   # each spare row's coefficients now

    def solve(self, x0, hi, cost, ks, dirs, lo, up) -> tuple[str, np.ndarray | None, float]:
        """Solve with the collision rows ``lo <= dirs . p^ks <= up`` (R rows), each instant's rows in
        that instant's spare slots in their order."""
        h = self._h
        h.change_col_bounds(self._x0, x0, x0)
        h.change_row_bounds(self._var_rows, np.full(len(self._var_rows), -np.inf), hi)
        diff = np.flatnonzero(cost != self._cost)
        if diff.size:
            h._h.changeColsCost(len(diff), diff.astype(np.int32), cost[diff].astype(float))
            self._cost = cost.copy()
        ks = np.asarray(ks, dtype=np.int64)
        order = np.argsort(ks, kind="stable")
        rank = np.empty(len(ks), dtype=np.int64)
        rank[order] = np.arange(len(ks)) - np.searchsorted(ks[order], ks[order], side="left")
        if len(ks) and rank.max() >= self.slots:
            return "error: too many collision rows", None, float("nan")
        slot = ks * self.slots + rank
        coef = dirs[:, :1] * self._coef_map[ks, 0] + dirs[:, 1:] * self._coef_map[ks, 1]    # (R, width)
        for q in np.flatnonzero(np.any(coef != self._coef[slot], axis=1)):  # most rows keep their face step after step
            k, row = ks[q], self._first + slot[q]
            for col, val in zip(self._cols_pad[k, : self._n_cols_k[k]], coef[q, : self._n_cols_k[k]]):
                h.change_coeff(int(row), int(col), float(val))
            self._coef[slot[q]] = coef[q]
        used = (self._first + slot).astype(np.int32)
        free = np.setdiff1d(self._used, used).astype(np.int32)
        if free.size:
            h.change_row_bounds(free, np.full(free.size, -np.inf), np.full(free.size, np.inf))
        if used.size:
            h.change_row_bounds(used, np.asarray(lo, dtype=float), np.asarray(up, dtype=float))
        self._used = used
        h.run(self.time_limit)
        res = h.result(0.0)
        if not res.has_solution or res.x is None:
            return res.status, None, float("nan")
        return res.status, res.x, res.objective
