"""The solver-backend interface of the controller.

Two ways to solve a :class:`~nbtrack.control.cftoc.MILPArrays`:

- a **persistent model** (:class:`PersistentModel`): built once from the arrays, then per step
  its column/row bounds and single coefficients change and it is re-run within a time limit;
  the status, objective and solution are read back, and the model can be written to MPS/LP.
  The implementation is HiGHS (:class:`nbtrack.control.highs.HighsModel`): the closed loop keeps
  warm models, and only HiGHS is fast enough there.
- a **one-shot solve** (:func:`solve_once`): a fresh model with the given column bounds, solved
  once cold. HiGHS is the default; SCIP (PySCIPOpt, ``pip install -e '.[scip]'``) and Gurobi
  (gurobipy, ``pip install -e '.[gurobi]'``) are optional backends, imported only when asked for,
  so their packages stay optional extras. :func:`solve_file` solves an MPS file with any of them
  and times only the solve call (``benchmarks/bench_backends.py``).

No solve raises for a solver outcome: every outcome is a :class:`SolveResult` with a status
string ("optimal", "time_limit", "infeasible", ..., "error: ...").
"""

from __future__ import annotations

import os
import tempfile
import time
from typing import Protocol

import numpy as np

from .cftoc import MILPArrays
from .highs import HighsModel
from .result import SolveResult

BACKENDS = ("highs", "scip", "gurobi")
#: the Python package each backend needs
MODULES = {"highs": "highspy", "scip": "pyscipopt", "gurobi": "gurobipy"}


class PersistentModel(Protocol):
    """A persistent LP/MILP built from :class:`MILPArrays` (HiGHS: :class:`~nbtrack.control.highs.HighsModel`).

    Index arguments are int32 arrays of columns/rows of the arrays the model was built from.
    """

    def change_col_bounds(self, cols: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> None:
        """Set the bounds of columns ``cols``."""
        ...

    def change_row_bounds(self, rows: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> None:
        """Set the bounds of rows ``rows``."""
        ...

    def change_coeff(self, row: int, col: int, value: float) -> None:
        """Set one matrix coefficient."""
        ...

    def clear_solver(self) -> None:
        """Forget the basis and the last solution (the next run starts cold, as a fresh model)."""
        ...

    def run(self, time_limit_s: float) -> None:
        """Solve, allowing at most ``time_limit_s`` s for this call."""
        ...

    def status(self) -> str:
        """Status of the last run ("optimal", "infeasible", "time_limit", ...)."""
        ...

    def objective(self) -> float:
        """Objective of the last run's solution (nan without one)."""
        ...

    def solution(self) -> np.ndarray:
        """Column values of the last run (its solution when :meth:`status` is "optimal";
        :meth:`result` checks primal feasibility)."""
        ...

    def result(self, t0: float) -> SolveResult:
        """The last run as a :class:`SolveResult`, timed from ``t0`` (``time.perf_counter()``)."""
        ...

    def write(self, path: str) -> None:
        """Write the model with its current bounds to ``path`` (.mps or .lp)."""
        ...


def persistent_model(milp: MILPArrays, col_lb: np.ndarray | None = None, col_ub: np.ndarray | None = None,
                     time_limit_s: float = 1.0, mip_rel_gap: float = 1e-7,
                     relax: bool = False) -> PersistentModel:
    """A persistent HiGHS model of ``milp`` (``relax``: its continuous relaxation)."""
    return HighsModel(milp, col_lb, col_ub, time_limit_s, mip_rel_gap, relax)


def solve_once(milp: MILPArrays, col_lb: np.ndarray, col_ub: np.ndarray, time_limit_s: float = 1.0,
               mip_rel_gap: float = 1e-7, backend: str = "highs") -> SolveResult:
    """Build a fresh model of ``milp`` with the given column bounds and solve it once, cold.

    ``backend``: "highs" (default), "scip" or "gurobi" (optional packages, imported here; SCIP and
    Gurobi read the model from a temporary MPS file that HiGHS writes). Never raises for a
    solver outcome; an unknown backend or a missing package is an "error: ..." result.
    """
    t0 = time.perf_counter()
    if backend == "highs":
        try:
            h = HighsModel(milp, col_lb, col_ub, time_limit_s, mip_rel_gap)
            h.run(time_limit_s)
            return h.result(t0)
        except Exception as exc:  # a solver fault must never crash the controller
            return SolveResult(f"error: {exc}", False, float("nan"), None, time.perf_counter() - t0)
    if backend not in BACKENDS:
        return SolveResult(f"error: unknown backend {backend!r} (one of {BACKENDS})", False,
                           float("nan"), None, 0.0)
    fd, path = tempfile.mkstemp(suffix=".mps")
    os.close(fd)
    try:
        write_mps(milp, path, col_lb, col_ub)
        return _FILE_SOLVERS[backend](path, time_limit_s, mip_rel_gap, t0)
    except Exception as exc:  # noqa: BLE001 -- missing package, licence, solver fault
        return SolveResult(f"error: {type(exc).__name__}: {exc}", False, float("nan"), None,
                           time.perf_counter() - t0)
    finally:
        os.unlink(path)


def solve_file(path: str, backend: str = "highs", mip_rel_gap: float = 1e-7,
               time_limit_s: float = 1e30) -> tuple[float, SolveResult]:
    """Solve the MPS/LP file ``path`` cold with ``backend``, one thread; returns the time of the
    solve call alone (s, reading the file not counted) and the result (``x`` in file column order).
    Raises ImportError when the backend's package is missing."""
    return _FILE_SOLVERS[backend](str(path), time_limit_s, mip_rel_gap, None, timed=True)


def available(backends: tuple[str, ...] = BACKENDS) -> list[str]:
    """The backends whose Python package imports (HiGHS always)."""
    import importlib.util

    return [b for b in backends if importlib.util.find_spec(MODULES[b]) is not None]


def write_mps(milp: MILPArrays, path: str, col_lb: np.ndarray | None = None,
              col_ub: np.ndarray | None = None) -> None:
    """Write ``milp`` with the given column bounds (default its own) to ``path`` (.mps, .lp)."""
    HighsModel(milp, col_lb, col_ub).write(str(path))


# --- the file-based adapters (HiGHS, SCIP, Gurobi) ------------------------------------------
def _highs_file(path, time_limit_s, gap, t0, timed=False):
    h = HighsModel.read(path, time_limit_s, gap)
    ts = time.perf_counter()
    h.run(time_limit_s)
    dt = time.perf_counter() - ts
    res = h.result(ts if t0 is None else t0)
    return (dt, res) if timed else res


def _scip_file(path, time_limit_s, gap, t0, timed=False):
    import pyscipopt

    m = pyscipopt.Model()
    m.hideOutput()
    m.setParam("limits/gap", gap)
    m.setParam("parallel/maxnthreads", 1)
    if time_limit_s < 1e20:
        m.setParam("limits/time", float(time_limit_s))
    m.readProblem(str(path))
    ts = time.perf_counter()
    m.optimize()
    dt = time.perf_counter() - ts
    st = m.getStatus()
    status = {"optimal": "optimal", "gaplimit": "optimal", "infeasible": "infeasible",
              "unbounded": "unbounded", "inforunbd": "infeasible", "timelimit": "time_limit"}.get(st, st)
    has = m.getNSols() > 0 and status in ("optimal", "time_limit")
    x = np.array([m.getVal(v) for v in m.getVars()]) if has else None
    obj = float(m.getObjVal()) if has else float("nan")
    res = SolveResult(status, has, obj, x, time.perf_counter() - (ts if t0 is None else t0),
                      float(m.getGap()) if has else float("nan"), int(m.getNNodes()))
    return (dt, res) if timed else res


def _gurobi_file(path, time_limit_s, gap, t0, timed=False):
    import gurobipy

    env = gurobipy.Env(params={"OutputFlag": 0})
    m = gurobipy.read(str(path), env)
    m.Params.MIPGap, m.Params.Threads = gap, 1
    if time_limit_s < 1e20:
        m.Params.TimeLimit = float(time_limit_s)
    ts = time.perf_counter()
    m.optimize()
    dt = time.perf_counter() - ts
    g = gurobipy.GRB
    status = {g.OPTIMAL: "optimal", g.INFEASIBLE: "infeasible", g.INF_OR_UNBD: "infeasible",
              g.UNBOUNDED: "unbounded", g.TIME_LIMIT: "time_limit"}.get(m.Status, f"error: status {m.Status}")
    has = m.SolCount > 0
    x = np.array(m.getAttr("X", m.getVars())) if has else None
    obj = float(m.ObjVal) if has else float("nan")
    res = SolveResult(status, has, obj, x, time.perf_counter() - (ts if t0 is None else t0),
                      float(m.MIPGap) if has and m.IsMIP else float("nan"),
                      int(m.NodeCount) if m.IsMIP else 0)
    return (dt, res) if timed else res


_FILE_SOLVERS = {"highs": _highs_file, "scip": _scip_file, "gurobi": _gurobi_file}
