"""HiGHS backend through highspy's array API: silent, single-threaded, time-limited.

One :class:`HighsSolver` holds one HiGHS model, passed once with ``passModel``; a solve
changes only column bounds (``changeColsBounds``, e.g. the initial state) and re-runs.
HiGHS applies ``time_limit`` to each ``run()`` (measured with highspy 1.16), so it is set
once. Solves never raise: every outcome is a :class:`SolveResult` with a status string.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import highspy
import numpy as np

from .cftoc import MILPArrays

_MS = highspy.HighsModelStatus
_STATUS = {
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


@dataclass(frozen=True)
class SolveResult:
    """Outcome of one solve.

    ``status``: "optimal", "time_limit", "infeasible", ... or "error". ``has_solution`` is
    True when ``x`` is a primal-feasible column vector (optimal or an incumbent).
    ``time_s`` is the wall time of the solve call including bound changes (s).
    """

    status: str
    has_solution: bool
    objective: float
    x: np.ndarray | None
    time_s: float
    mip_gap: float = float("nan")
    nodes: int = 0

    @property
    def optimal(self) -> bool:
        return self.status == "optimal"


# the bare pybind class: the Python wrapper prints a banner on stdout when first made,
# which would spoil the one JSON line of ``nbtrack milp-export``
_HighsClass = getattr(highspy, "_Highs", highspy.Highs)


def _new_highs(time_limit_s: float, mip_rel_gap: float):
    """A silent, single-threaded HiGHS instance with the given limits."""
    h = _HighsClass()
    for name, value in (("output_flag", False), ("threads", 1), ("time_limit", float(time_limit_s)),
                        ("mip_rel_gap", float(mip_rel_gap)), ("random_seed", 0)):
        h.setOptionValue(name, value)
    return h


def run_within(h, time_limit_s: float) -> None:
    """Run ``h`` allowing at most ``time_limit_s`` s for this call.

    HiGHS compares ``time_limit`` with the run time accumulated over *all* runs of one
    instance (HiGHS issues #1331, #1477), so a persistent model re-run every step would, after
    enough steps, stop at once with "time limit". The limit is moved on by the run time so far.
    """
    h.setOptionValue("time_limit", float(h.getRunTime()) + float(time_limit_s))
    h.run()


def _pass(h: highspy.Highs, m: MILPArrays, col_lb: np.ndarray, col_ub: np.ndarray) -> None:
    A = m.A.tocsc()
    h.passModel(int(m.n_cols), int(m.n_rows), int(A.nnz), 1, 1, float(m.offset),
                np.ascontiguousarray(m.c, dtype=np.float64),
                np.ascontiguousarray(col_lb, dtype=np.float64),
                np.ascontiguousarray(col_ub, dtype=np.float64),
                np.ascontiguousarray(m.row_lb, dtype=np.float64),
                np.ascontiguousarray(m.row_ub, dtype=np.float64),
                np.ascontiguousarray(A.indptr[:-1], dtype=np.int32),
                np.ascontiguousarray(A.indices, dtype=np.int32),
                np.ascontiguousarray(A.data, dtype=np.float64),
                np.ascontiguousarray(m.integrality, dtype=np.int32))


class HighsSolver:
    """A persistent HiGHS model of one :class:`MILPArrays`.

    ``time_limit_s`` bounds each solve (s); ``mip_rel_gap`` is HiGHS's relative MIP gap.
    """

    def __init__(self, milp: MILPArrays, time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7):
        self.milp = milp
        self.time_limit_s = float(time_limit_s)
        self._h = _new_highs(time_limit_s, mip_rel_gap)
        _pass(self._h, milp, milp.col_lb, milp.col_ub)
        self._x0_idx = np.ascontiguousarray(milp.x_cols[0], dtype=np.int32)

    def set_x0(self, x0: np.ndarray) -> None:
        """Fix the initial-state columns to ``x0``."""
        x0 = np.ascontiguousarray(x0, dtype=np.float64)
        self._h.changeColsBounds(len(self._x0_idx), self._x0_idx, x0, x0)

    def solve(self, x0: np.ndarray | None = None) -> SolveResult:
        """Solve with the initial state ``x0`` (kept from the last call when None)."""
        t0 = time.perf_counter()
        try:
            if x0 is not None:
                self.set_x0(x0)
            run_within(self._h, self.time_limit_s)
            return _result(self._h, t0)
        except Exception as exc:  # a solver fault must never crash the controller
            return SolveResult(f"error: {exc}", False, float("nan"), None,
                               time.perf_counter() - t0)

    def write(self, path: str) -> None:
        """Write the current model (with the current x^0 bounds) to ``path`` (.mps, .lp)."""
        self._h.writeModel(str(path))


def _result(h: highspy.Highs, t0: float) -> SolveResult:
    ms = h.getModelStatus()
    status = _STATUS.get(ms, "error: " + h.modelStatusToString(ms))
    info = h.getInfo()
    feasible = info.primal_solution_status == 2  # kSolutionStatusFeasible
    x = np.array(h.getSolution().col_value) if feasible else None
    obj = float(info.objective_function_value) if feasible else float("nan")
    nodes = int(info.mip_node_count) if info.mip_node_count >= 0 else 0
    return SolveResult(status, feasible, obj, x, time.perf_counter() - t0,
                       float(info.mip_gap), nodes)


def solve_once(milp: MILPArrays, col_lb: np.ndarray, col_ub: np.ndarray,
               time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7) -> SolveResult:
    """Build a fresh HiGHS model with the given column bounds and solve it once."""
    t0 = time.perf_counter()
    try:
        h = _new_highs(time_limit_s, mip_rel_gap)
        _pass(h, milp, col_lb, col_ub)
        h.run()
        return _result(h, t0)
    except Exception as exc:
        return SolveResult(f"error: {exc}", False, float("nan"), None, time.perf_counter() - t0)
