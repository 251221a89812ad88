"""Formulations of one controller step: how a subsystem's MILP is built and solved, the models
they share and the solver state a vehicle keeps.

``"paper"``: the paper's model (eqs. 2-13) built once per subsystem size and kept in one
persistent HiGHS model; per step only the initial-state bounds change.
``"fast"``: an exact reformulation with the same optimum (:mod:`nbtrack.control.fast`).
Both return the solver's :class:`~nbtrack.control.backend.SolveResult` and the own
vehicle's planned inputs (N, 2), and keep the last :class:`Plan` for inspection (decoded when read).

:class:`Models` holds what is built once per :class:`~nbtrack.control.mpc.DistributedMPC` and
shared read-only by its controllers: the paper-form model of every subsystem size 1..n_max and,
for "fast", the one-sided template of every size 2..n_max. :class:`SolverState` holds one
vehicle's persistent solvers, shared by its formulations of every size.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Mapping, Protocol

import numpy as np

from ..errors import InputError
from .fast import FastFormulation, FastTemplate, RelaxedLP
from .highs import HighsSolver
from .params import MPCParams
from .result import SolveResult
from .state import SolverState
from .subsystem import KeepsLastPlan, Plan, SubsystemModel, build_subsystem_model, directions, pairs


@dataclass(frozen=True)
class Models:
    """The models of one controller configuration, built once (SPEC decision 6).

    ``subsystem[n]``: the paper-form :class:`SubsystemModel` of n vehicles;
    ``templates[n]``: the fast formulation's one-sided template of n >= 2 vehicles (empty for
    "paper"). Both are read-only mappings.
    """

    params: MPCParams
    subsystem: Mapping[int, SubsystemModel]
    templates: Mapping[int, FastTemplate]

    @classmethod
    def build(cls, params: MPCParams, sizes=None, fast: bool | None = None) -> "Models":
        """The models of ``sizes`` (default 1..n_max); the fast templates too when ``fast``
        (default: when ``params.control.formulation`` is "fast")."""
        sizes = tuple(range(1, params.control.n_max + 1)) if sizes is None else tuple(sorted(set(sizes)))
        subsystem = {n: build_subsystem_model(n, params) for n in sizes}
        templates = {}
        if params.control.formulation == "fast" if fast is None else fast:
            templates = {n: FastTemplate(n, params) for n in sizes if n >= 2}
        return cls(params, MappingProxyType(subsystem), MappingProxyType(templates))

    @classmethod
    def shared(cls, params: MPCParams) -> "Models":
        """The models of ``params`` (sizes 1..n_max, fast templates as the formulation needs),
        built once per process and shared by every controller of those parameters: a campaign's
        worker flies run after run without rebuilding them. They are read-only, so a run's
        results do not depend on the runs before it in the process (tests/test_process_reuse.py)."""
        return _shared_models(params)

    def model(self, n: int) -> SubsystemModel:
        """The paper-form model of ``n`` vehicles."""
        if n not in self.subsystem:
            raise InputError("subsystem size", n, f"one of the built sizes {sorted(self.subsystem)}")
        return self.subsystem[n]

    def template(self, n: int) -> FastTemplate:
        """The one-sided template of ``n`` >= 2 vehicles."""
        if n not in self.templates:
            raise InputError("subsystem size", n, f"one of the built fast sizes {sorted(self.templates)}")
        return self.templates[n]


@lru_cache(maxsize=8)
def _shared_models(params: MPCParams) -> Models:
    return Models.build(params)


class Formulation(Protocol):
    """One subsystem size's step solver."""

    n_binaries: int
    last_plan: Plan | None

    def solve(self, states: np.ndarray, targets: np.ndarray,
              own: int = 0) -> tuple[SolveResult, np.ndarray | None]:
        """Solve for subsystem ``states`` (n, 4) and ``targets`` (n, 2); return the result
        and the planned inputs (N, 2) of vehicle ``own`` (None without a solution)."""
        ...

    def write(self, path: str, states: np.ndarray, targets: np.ndarray) -> SolveResult:
        """Write this step's MILP to ``path`` (MPS/LP by suffix) and return its solve."""
        ...


class PaperFormulation(KeepsLastPlan):
    """The paper's MILP for one subsystem size in a persistent HiGHS model (kept in ``state``)."""

    def __init__(self, models: Models, n: int, state: SolverState | None = None):
        p = models.params.control
        self.model = models.model(n)
        state = SolverState() if state is None else state
        if n not in state.paper:
            # cold: HiGHS's MIP would otherwise start from the last solution, and its result
            # (within the MIP gap) would depend on the solves before
            state.paper[n] = HighsSolver(self.model.milp, p.time_limit, p.mip_rel_gap, cold=True)
        self.solver = state.paper[n]
        self.n_binaries = self.model.milp.n_binaries

    def solve(self, states, targets, own: int = 0) -> tuple[SolveResult, np.ndarray | None]:
        """Solve the step; returns the result and vehicle ``own``'s inputs (N, 2)."""
        band = self._band_rows(states)
        m = self.solver.model
        if band.size:  # eq. 6 / 10 at k = 0 with x^0 inside the eps band: that row alone is infeasible
            m.change_row_bounds(band, np.full(band.size, -np.inf), np.full(band.size, np.inf))
        res = self.solver.solve(self.model.initial_state(states, targets))
        if band.size:
            m.change_row_bounds(band, self.model.milp.row_lb[band], self.model.milp.row_ub[band])
        self._keep_plan(self.model.decode, res.x if res.has_solution else None)
        if not res.has_solution:
            return res, None
        return res, self.model.own_inputs(res.x, own)

    def _band_rows(self, states) -> np.ndarray:
        """Rows of eqs. 6 and 10 at k = 0 (x^0 is fixed there) whose pair projection lies strictly inside
        the eps band ``(d, d + eps)``: neither value of the binary satisfies eqs. 5/6 (9/10) there, so the
        whole MILP would be infeasible. They are relaxed for the solve (the binary of a k = 0 term is a
        constant of the cost; b = 0 is then admitted for a pair less than eps beyond its limit)."""
        p, n = self.model.params.control, self.model.n
        if n < 2:
            return np.zeros(0, dtype=np.int32)
        st = np.asarray(states, dtype=float).reshape(n, 4)
        s, c = directions(p.n_gamma)
        ii, jj = np.array(pairs(n)).T
        w = st[ii, :2] - st[jj, :2]
        proj = w[:, :1] * s + w[:, 1:2] * c                          # (P, n_gamma), the k = 0 block
        grp = self.model.milp.row_groups
        out = []
        for label, d in (("com_lower", p.d_com_face), ("col_lower", p.d_col_at_steps)):
            inside = ((proj > d) & (proj < d + p.eps)).ravel()
            if inside.any():
                out.append(np.asarray(grp[label])[: inside.size][inside])
        return np.concatenate(out).astype(np.int32) if out else np.zeros(0, dtype=np.int32)

    def write(self, path: str, states, targets) -> SolveResult:
        """Solve the step, then write its MILP (initial state fixed by bounds) to ``path``."""
        res, _ = self.solve(states, targets)
        self.solver.write(path)
        return res


def make_formulation(models: Models, n: int, state: SolverState | None = None) -> Formulation:
    """The step solver of ``n`` vehicles named by ``models.params.control.formulation``, keeping
    its persistent solvers in the vehicle's ``state``."""
    if models.params.control.formulation == "paper":
        return PaperFormulation(models, n, state)

    return FastFormulation(models, n, state=state)
