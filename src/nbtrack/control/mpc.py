"""The distributed model-predictive controller (paper Section II-B).

Each vehicle has its own :class:`VehicleController`. Per time step it selects its local
subsystem from what it can know (the vehicles within communication range, nearest first,
at most ``n_max`` including itself, SPEC decision 6), solves that subsystem's MILP and
applies only its own first input. The models of every subsystem size 1..n_max are built once
at start-up (:class:`~nbtrack.control.formulation.Models`); each vehicle keeps its own warm
solvers (:class:`~nbtrack.control.formulation.SolverState`). A failed or timed-out solve never
raises: the controller applies the shifted previous plan if it is still admissible, else it
brakes within the limits. The vehicles move by :func:`nbtrack.plant.step`.

A step's result does not depend on the warm state of the solvers (the solves before it): ties
are broken by a fixed perturbation of the input costs (:func:`~nbtrack.control.subsystem.tie_break_weights`),
and the applied plan is quantised to :data:`INPUT_QUANTUM`, so that two bases of the same
optimal vertex, whose solutions differ in the last bits, give the same plan (docs/control.md,
"Results independent of warm starts").
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .formulation import Formulation, Models, SolverState, make_formulation
from .params import MPCParams
from .subsystem import directions


#: grid (m/s^2) of the applied plan's inputs (rounded to the nearest grid point)
INPUT_QUANTUM = 1e-6
#: tolerance (m/s, m/s^2) of the shifted plan's admissibility test: above the drift that the
#: quantisation can add over a horizon (N T sqrt(2) INPUT_QUANTUM / 2 = 3.5e-6 for N = 5, T = 1 s)
ADMISSIBLE_TOL = 1e-5


def quantise(inputs: np.ndarray) -> np.ndarray:
    """``inputs`` (m/s^2) rounded to the nearest point of the :data:`INPUT_QUANTUM` grid.

    Solutions of the same optimal vertex read from two different bases differ by ~1e-12 m/s^2
    (measured up to 1.6e-11); on the grid they are equal unless a rounding boundary (a
    half-grid point) lies between them: probability |du| / 1e-6, ~2e-6 per entry
    (docs/control.md). Rounding to the nearest point, not toward zero: the applied inputs are on
    the grid, so with T = 1 s the velocities are too, and inputs such as "stop" (a = -v / T) or
    0 fall on grid points -- the centres of the rounding cells, not their boundaries. An input
    may move by up to sqrt(2)/2 1e-6 m/s^2, so |a| <= a_max + 7.1e-7 m/s^2 and
    |v| <= v_max + T 7.1e-7 m/s (the polygons are inscribed in the limits, SPEC 7).
    """
    # + 0.0 turns -0.0 into 0.0, so equal plans have equal bits
    return np.rint(np.asarray(inputs, dtype=float) / INPUT_QUANTUM) * INPUT_QUANTUM + 0.0


def select_subsystem(v: int, positions: np.ndarray, comm_range: float, n_max: int) -> np.ndarray:
    """Indices of vehicle ``v``'s subsystem: ``v`` first, then the vehicles within
    ``comm_range`` (m) of it, nearest first (ties by index), at most ``n_max`` in all."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 2)
    dist = np.hypot(*(pos - pos[v]).T)
    others = [j for j in np.lexsort((np.arange(len(pos)), dist)) if j != v and dist[j] <= comm_range]
    return np.array([v] + others[: n_max - 1], dtype=np.int64)


def brake_input(velocity: np.ndarray, params: MPCParams) -> np.ndarray:
    """Acceleration (m/s^2) that slows ``velocity`` (m/s) along itself, inside the
    acceleration polygon; the new speed is a shrunk copy of the old, so it stays admissible."""
    vel = np.asarray(velocity, dtype=float)
    a = -vel / params.control.sample_time
    norm = float(np.hypot(*a))
    limit = params.control.a_face  # radius of the circle inscribed in the acceleration polygon
    return a if norm <= limit else a * (limit / norm)


def _admissible(vel: np.ndarray, a: np.ndarray, params: MPCParams, tol: float = ADMISSIBLE_TOL) -> bool:
    """True when ``a`` and ``vel + T a`` lie inside their polygons (eqs. vlim, alim)."""
    p = params.control
    s, c = directions(p.n_gamma)
    v1 = vel + p.sample_time * a
    return bool(np.all(a[0] * s + a[1] * c <= p.a_face + tol)
                and np.all(v1[0] * s + v1[1] * c <= p.v_face + tol))


@dataclass(frozen=True)
class SolveInfo:
    """Statistics of one controller step.

    ``status``: the solver's status ("optimal", "time_limit", "infeasible", "error: ...").
    ``objective``: MILP objective of the applied plan (nan on fallback).
    ``solve_time_s``: wall time of the whole step (selection, model update, solve) in s.
    ``fallback``: True when the input is not from this step's solve; ``fallback_reason``
    says which fallback ("shifted plan" / "brake") and why. ``vehicles``: global indices of
    the subsystem, the controlled vehicle first.
    """

    status: str
    objective: float
    solve_time_s: float
    fallback: bool
    fallback_reason: str | None
    subsystem_size: int
    n_binaries: int
    vehicles: tuple[int, ...]
    nodes: int = 0


class VehicleController:
    """The controller of one vehicle: a formulation per subsystem size over the shared
    ``models`` (built here when not given), its warm solvers and its previous plan."""

    def __init__(self, params: MPCParams, models: Models | None = None):
        self.params = params
        self._models = Models.build(params) if models is None else models
        self._forms: dict[int, Formulation] = {}
        self._solvers = SolverState()  # this vehicle's persistent solvers, shared by its formulations
        self._plan: np.ndarray | None = None  # own planned inputs (N, 2) of the last solve
        self._age = 0  # steps since that plan was made

    def _formulation(self, n: int) -> Formulation:
        if n not in self._forms:
            self._forms[n] = make_formulation(self._models, n, self._solvers)
        return self._forms[n]

    def control(self, states: np.ndarray, targets: np.ndarray, own: int = 0,
                vehicles: tuple[int, ...] | None = None) -> tuple[np.ndarray, SolveInfo]:
        """First input (2,) of the own vehicle (row ``own``) for the subsystem ``states``
        (n, 4) and ``targets`` (n, 2), and the step's :class:`SolveInfo`."""
        t0 = time.perf_counter()
        st = np.asarray(states, dtype=float).reshape(-1, 4)
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        n = st.shape[0]
        if n not in self._models.subsystem:
            raise InputError("subsystem size", n, f"1..{max(self._models.subsystem)} vehicles")
        vehicles = tuple(range(n)) if vehicles is None else tuple(vehicles)
        form = self._formulation(n)
        res, plan_inputs = form.solve(st, tg, own)
        if res.has_solution and plan_inputs is not None and np.all(np.isfinite(plan_inputs)):
            self._plan, self._age = quantise(plan_inputs), 0
            u = self._plan[0].copy()
            return u, SolveInfo(res.status, res.objective, time.perf_counter() - t0, False, None,
                                n, form.n_binaries, vehicles, res.nodes)
        u, reason = self._fallback(st[own, 2:], res.status)
        return u, SolveInfo(res.status, float("nan"), time.perf_counter() - t0, True, reason,
                            n, form.n_binaries, vehicles, res.nodes)

    def cold_start(self) -> None:
        """Drop the warm solvers (rebuilt cold on next use); the plan is kept. The mission calls it
        on a fixed schedule (``control.cold_start_steps``), so warm state is a function of the step index."""
        self._forms.clear()
        self._solvers = SolverState()

    def state_dict(self) -> dict:
        """Memory carried between steps: ``plan`` (N, 2) m/s^2 or None, ``age`` in steps (checkpoints)."""
        return {"plan": None if self._plan is None else self._plan.copy(), "age": int(self._age)}

    def load_state(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        plan = state["plan"]
        self._plan = None if plan is None else np.asarray(plan, dtype=float).reshape(-1, 2).copy()
        self._age = int(state["age"])

    def _fallback(self, vel: np.ndarray, status: str) -> tuple[np.ndarray, str]:
        """The shifted previous plan if admissible, else braking."""
        self._age += 1
        if self._plan is not None and self._age < len(self._plan):
            u = self._plan[self._age].copy()
            if _admissible(vel, u, self.params):
                return u, f"shifted plan ({status})"
        self._plan = None
        return brake_input(vel, self.params), f"brake ({status})"


class DistributedMPC:
    """One :class:`VehicleController` per vehicle over the :class:`Models` of sizes 1..n_max,
    built once per process for these parameters (:meth:`Models.shared`)."""

    def __init__(self, params: MPCParams | None = None):
        self.params = MPCParams() if params is None else params
        self.models = Models.shared(self.params)
        self._controllers: dict[int, VehicleController] = {}

    def controller(self, v: int) -> VehicleController:
        """Vehicle ``v``'s controller (created on first use)."""
        if v not in self._controllers:
            self._controllers[v] = VehicleController(self.params, self.models)
        return self._controllers[v]

    def cold_start(self) -> None:
        """Every controller's :meth:`VehicleController.cold_start`."""
        for c in self._controllers.values():
            c.cold_start()

    def control(self, v: int, states: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, SolveInfo]:
        """Vehicle ``v``'s input (2,) in m/s^2 from all ``states`` (n, 4) and ``targets``
        (n, 2), of which it uses only the vehicles within ``comm_range``."""
        st = np.asarray(states, dtype=float).reshape(-1, 4)
        tg = np.asarray(targets, dtype=float).reshape(-1, 2)
        if not 0 <= v < st.shape[0] or tg.shape[0] != st.shape[0]:
            raise InputError("v", v, f"a vehicle index 0..{st.shape[0] - 1} with one target each")
        idx = select_subsystem(v, st[:, :2], self.params.comm_range, self.params.control.n_max)
        # the model orders the subsystem by vehicle index, so two vehicles with the same
        # subsystem solve the same MILP and break ties (degenerate optima) the same way
        order = np.sort(idx)
        own = int(np.searchsorted(order, v))
        return self.controller(v).control(st[order], tg[order], own, tuple(idx.tolist()))

    def step(self, states: np.ndarray, targets: np.ndarray) -> tuple[np.ndarray, list[SolveInfo]]:
        """Inputs (n, 2) of all vehicles for one time step, each from its own controller."""
        st = np.asarray(states, dtype=float).reshape(-1, 4)
        out = np.zeros((st.shape[0], 2))
        infos = []
        for v in range(st.shape[0]):
            out[v], info = self.control(v, st, targets)
            infos.append(info)
        return out, infos
