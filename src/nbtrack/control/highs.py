"""HiGHS, the controller's solver backend (:mod:`nbtrack.control.backend`), through highspy's
array API: silent, single-threaded, time-limited per run.

:class:`HighsModel` is the persistent model of the backend protocol: passed once with
``passModel``; per step only bounds (``changeColsBounds``, ``changeRowsBounds``) and single
coefficients (``changeCoeff``) change, and it is re-run. :class:`HighsSolver` is the paper
formulation's persistent MILP whose initial-state columns are fixed per solve.
Solves never raise: every outcome is a :class:`~nbtrack.control.backend.SolveResult`.
"""

from __future__ import annotations

import time

import highspy
import numpy as np

from .result import SolveResult
from .cftoc import MILPArrays

__all__ = ["STATUS", "HighsModel", "HighsSolver", "SolveResult", "new_highs", "run_within"]

_MS = highspy.HighsModelStatus
#: HiGHS model status -> the backend's status string
STATUS = {
    _MS.kOptimal: "optimal",
    _MS.kInfeasible: "infeasible",
    _MS.kUnboundedOrInfeasible: "infeasible",
    _MS.kUnbounded: "unbounded",
    _MS.kTimeLimit: "time_limit",
    _MS.kIterationLimit: "iteration_limit",
    _MS.kSolutionLimit: "solution_limit",
    _MS.kInterrupt: "interrupted",
    _MS.kMemoryLimit: "memory_limit",
}

# the bare pybind class: the Python wrapper prints a banner on stdout when first made,
# which would spoil the one JSON line of ``nbtrack milp-export``
_HighsClass = getattr(highspy, "_Highs", highspy.Highs)


def new_highs(time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7):
    """A silent, single-threaded HiGHS instance with the given limits (random seed 0)."""
    h = _HighsClass()
    for name, value in (("output_flag", False), ("threads", 1), ("time_limit", float(time_limit_s)),
                        ("mip_rel_gap", float(mip_rel_gap)), ("random_seed", 0)):
        h.setOptionValue(name, value)
    return h


def run_within(h, time_limit_s: float) -> None:
    """Run the highspy instance ``h`` allowing at most ``time_limit_s`` s for this call.

    HiGHS compares ``time_limit`` with the run time accumulated over *all* runs of one
    instance (HiGHS issues #1331, #1477), so a persistent model re-run every step would, after
    enough steps, stop at once with "time limit". The limit is moved on by the run time so far.
    """
    h.setOptionValue("time_limit", float(h.getRunTime()) + float(time_limit_s))
    h.run()


def _f64(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _i32(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int32)


class HighsModel:
    """A persistent HiGHS model of one :class:`MILPArrays` (the backend's :class:`PersistentModel`).

    ``col_lb``/``col_ub`` default to the arrays' own; ``relax`` passes the continuous relaxation.
    """

    def __init__(self, milp: MILPArrays, col_lb: np.ndarray | None = None, col_ub: np.ndarray | None = None,
                 time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7, relax: bool = False):
        self._h = new_highs(time_limit_s, mip_rel_gap)
        m = milp
        A = m.A.tocsc()
        integrality = np.zeros_like(m.integrality) if relax else m.integrality
        self._mip = bool(np.any(integrality))
        self._h.passModel(int(m.n_cols), int(m.n_rows), int(A.nnz), 1, 1, float(m.offset), _f64(m.c),
                          _f64(m.col_lb if col_lb is None else col_lb),
                          _f64(m.col_ub if col_ub is None else col_ub),
                          _f64(m.row_lb), _f64(m.row_ub), _i32(A.indptr[:-1]), _i32(A.indices),
                          _f64(A.data), _i32(integrality))

    @classmethod
    def read(cls, path: str, time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7) -> "HighsModel":
        """A model read from an MPS/LP file."""
        self = cls.__new__(cls)
        self._h = new_highs(time_limit_s, mip_rel_gap)
        self._h.readModel(str(path))
        self._mip = True  # not known without reading the integrality back: read the MIP values
        return self

    def change_col_bounds(self, cols, lb, ub) -> None:
        self._h.changeColsBounds(len(cols), _i32(cols), _f64(lb), _f64(ub))

    def change_row_bounds(self, rows, lb, ub) -> None:
        self._h.changeRowsBounds(len(rows), _i32(rows), _f64(lb), _f64(ub))

    def change_coeff(self, row: int, col: int, value: float) -> None:
        self._h.changeCoeff(int(row), int(col), float(value))

    def clear_solver(self) -> None:
        self._h.clearSolver()

    def run(self, time_limit_s: float) -> None:
        run_within(self._h, time_limit_s)

    def status(self) -> str:
        ms = self._h.getModelStatus()
        return STATUS.get(ms, "error: " + self._h.modelStatusToString(ms))

    def info(self, name: str):
        """One value of the last run's HiGHS info (one value read: ~20x cheaper than ``getInfo()``)."""
        return self._h.getInfoValue(name)[1]

    def objective(self) -> float:
        return float(self.info("objective_function_value"))

    def solution(self) -> np.ndarray:
        """The last run's column values (a solution when :meth:`status` is "optimal")."""
        return np.array(self._h.getSolution().col_value)

    def result(self, t0: float) -> SolveResult:
        status = self.status()
        feasible = self.info("primal_solution_status") == 2  # kSolutionStatusFeasible
        x = self.solution() if feasible else None
        obj = self.objective() if feasible else float("nan")
        if not self._mip:  # an LP: no nodes, no MIP gap (two info reads fewer per alone solve)
            return SolveResult(status, feasible, obj, x, time.perf_counter() - t0)
        nodes = max(int(self.info("mip_node_count")), 0)
        return SolveResult(status, feasible, obj, x, time.perf_counter() - t0, float(self.info("mip_gap")), nodes)

    def write(self, path: str) -> None:
        self._h.writeModel(str(path))


class HighsSolver:
    """A persistent HiGHS MILP whose initial-state columns ``x^0`` are fixed per solve.

    ``time_limit_s`` bounds each solve (s); ``mip_rel_gap`` is HiGHS's relative MIP gap.
    ``cold``: every solve starts as a fresh model would (no basis, no previous solution as a
    start), so its result does not depend on the solves before it.
    """

    def __init__(self, milp: MILPArrays, time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7,
                 cold: bool = False):
        self.milp = milp
        self.time_limit_s = float(time_limit_s)
        self.cold = cold
        self.model = HighsModel(milp, None, None, time_limit_s, mip_rel_gap)
        self._x0_idx = _i32(milp.x_cols[0])

    def set_x0(self, x0: np.ndarray) -> None:
        """Fix the initial-state columns to ``x0``."""
        x0 = _f64(x0)
        self.model.change_col_bounds(self._x0_idx, x0, x0)

    def solve(self, x0: np.ndarray | None = None) -> SolveResult:
        """Solve with the initial state ``x0`` (kept from the last call when None)."""
        t0 = time.perf_counter()
        try:
            if x0 is not None:
                self.set_x0(x0)
            if self.cold:
                self.model.clear_solver()
            self.model.run(self.time_limit_s)
            return self.model.result(t0)
        except Exception as exc:  # a solver fault must never crash the controller
            return SolveResult(f"error: {exc}", False, float("nan"), None, time.perf_counter() - t0)

    def write(self, path: str) -> None:
        """Write the current model (with the current x^0 bounds) to ``path`` (.mps, .lp)."""
        self.model.write(path)
