"""The outcome of one solve, whatever the backend (:mod:`nbtrack.control.backend`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SolveResult:
    """Outcome of one solve.

    ``status``: "optimal", "time_limit", "infeasible", ... or "error...". ``has_solution`` is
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
