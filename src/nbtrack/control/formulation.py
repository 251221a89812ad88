"""Formulations of one controller step: how a subsystem's MILP is built and solved.

``"paper"``: the paper's model (eqs. 2-13) built once per subsystem size and kept in one
persistent HiGHS model; per step only the initial-state bounds change.
``"fast"``: an exact reformulation with the same optimum (:mod:`nbtrack.control.fast`).
Both return the solver's :class:`~nbtrack.control.highs.SolveResult` and the own
vehicle's planned inputs (N, 2), and keep the last decoded :class:`Plan` for inspection.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ..errors import InputError
from .highs import HighsSolver, SolveResult
from .params import MPCParams
from .tracking import Plan, TrackingModel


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


class PaperFormulation:
    """The paper's MILP for one subsystem size in a persistent HiGHS model."""

    def __init__(self, model: TrackingModel, params: MPCParams):
        self.model = model
        self.solver = HighsSolver(model.milp, params.time_limit_s, params.mip_rel_gap)
        self.n_binaries = model.milp.n_binaries
        self.last_plan: Plan | None = None

    def solve(self, states, targets, own: int = 0) -> tuple[SolveResult, np.ndarray | None]:
        """Solve the step; returns the result and vehicle ``own``'s inputs (N, 2)."""
        res = self.solver.solve(self.model.initial_state(states, targets))
        if not res.has_solution:
            self.last_plan = None
            return res, None
        self.last_plan = self.model.decode(res.x)
        return res, self.last_plan.inputs[:, own, :].copy()

    def write(self, path: str, states, targets) -> SolveResult:
        """Solve the step, then write its MILP (initial state fixed by bounds) to ``path``."""
        res, _ = self.solve(states, targets)
        self.solver.write(path)
        return res


def make_formulation(model: TrackingModel, params: MPCParams, shared: dict | None = None,
                     per_vehicle: dict | None = None) -> Formulation:
    """The step solver named by ``params.formulation``.

    ``shared`` is a cache of immutable per-size data (the fast formulation's templates)
    that the controllers of one :class:`~nbtrack.control.mpc.DistributedMPC` share.
    ``per_vehicle`` is one vehicle's cache of solver state (the fast formulation's persistent
    LPs) that its formulations of every subsystem size share.
    """
    if params.formulation == "paper":
        return PaperFormulation(model, params)
    if params.formulation == "fast":
        from .fast import FastFormulation
        templates = None if shared is None else shared.setdefault("fast_templates", {})
        solvers = None if per_vehicle is None else per_vehicle.setdefault("fast_lps", {})
        return FastFormulation(model, params, templates=templates, solvers=solvers)
    raise InputError("formulation", params.formulation, "'paper' or 'fast'")
