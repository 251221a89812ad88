"""One vehicle's persistent solvers (its warm models), shared by its formulations of every size."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: the formulations create what they keep here
    from .fast import RelaxedLP
    from .highs import HighsSolver


@dataclass
class SolverState:
    """One vehicle's persistent solvers (warm models), shared by its formulations of every size.

    ``paper[n]``: the paper formulation's HiGHS MILP of n vehicles; ``own_lp``: the fast
    formulation's one-vehicle LP; ``relaxed[n]``: its relaxed LP of n >= 2 vehicles.
    """

    paper: dict[int, HighsSolver] = field(default_factory=dict)
    own_lp: HighsSolver | None = None
    relaxed: dict[int, RelaxedLP] = field(default_factory=dict)
