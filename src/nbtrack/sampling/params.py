"""Parameters of the adaptive sampling strategy, with the paper's values (IV-B, IV-D)."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import InputError
from ..grid import Grid
from ..mapping import WEIGHTINGS, ImpactAreaEstimator, ProbabilisticMap, half_width_cells, make_kernel


@dataclass(frozen=True)
class SamplingParams:
    """Sampling-strategy parameters; the defaults are the paper's.

    Attributes
    ----------
    d_act:
        Action range, m: stage 1 looks at ``+-d_act`` around the vehicle (eq. 15). Paper 90 m.
    d_imp:
        Impact range, m: a sample informs ``+-d_imp`` around it (eq. 14). Paper 90 m.
    n_c:
        Number of stage-1 candidates. Paper 6.
    t_life:
        Lifetime of a sampling point from its creation, s. Paper 25 s.
    r_i:
        Correlation of the sampled cell with the other cells of its impact area. Paper 0.1.
    sigma2:
        Measurement-noise variance, (log10 units)^2 (SPEC decision 1). Paper 1e-4.
    n_m:
        Dwell time needed to process a sample, s (N_m). Paper 1 s.
    floor:
        Concentration floor before taking log10, kg m-3 (SPEC decision 1).
    weighting:
        Name of the impact-area weighting, one of :data:`nbtrack.mapping.WEIGHTINGS`;
        ``"literal"`` is the paper as printed (SPEC decision 3).
    """

    d_act: float = 90.0
    d_imp: float = 90.0
    n_c: int = 6
    t_life: float = 25.0
    r_i: float = 0.1
    sigma2: float = 1e-4
    n_m: float = 1.0
    floor: float = 1e-12
    weighting: str = "literal"

    def __post_init__(self) -> None:
        _check(self.d_act, "d_act", lambda v: v > 0, "a finite action range > 0 m")
        _check(self.d_imp, "d_imp", lambda v: v >= 0, "a finite impact range >= 0 m")
        if isinstance(self.n_c, bool) or int(self.n_c) != self.n_c or self.n_c < 1:
            raise InputError("n_c", self.n_c, "an integer number of candidates >= 1")
        _check(self.t_life, "t_life", lambda v: v > 0, "a finite lifetime > 0 s")
        _check(self.r_i, "r_i", lambda v: 0 <= v <= 1, "a correlation in [0, 1]")
        _check(self.sigma2, "sigma2", lambda v: v > 0, "a finite variance > 0 (log10 units)^2")
        _check(self.n_m, "n_m", lambda v: v >= 0, "a finite dwell time >= 0 s")
        _check(self.floor, "floor", lambda v: v > 0, "a finite concentration > 0 kg m-3")
        if self.weighting not in WEIGHTINGS:
            raise InputError("weighting", self.weighting, f"one of {sorted(WEIGHTINGS)}")
        if self.weighting == "gaussian" and not 0 < self.r_i < 1:
            raise InputError("r_i", self.r_i, "0 < r_i < 1 for the gaussian weighting")

    @property
    def floor_log10(self) -> float:
        """The floor in log10 kg m-3."""
        return math.log10(self.floor)

    def estimator(self, dx: float) -> ImpactAreaEstimator:
        """The impact-area estimator (eq. 14) of these parameters on cells of ``dx`` m."""
        return ImpactAreaEstimator(make_kernel(self.weighting, half_width_cells(self.d_imp, dx), self.r_i))

    def new_map(self, grid: Grid, vehicle: int = 0) -> ProbabilisticMap:
        """An empty map for ``vehicle`` on ``grid`` with these parameters' noise, floor and estimator."""
        return ProbabilisticMap(grid, vehicle, sigma2=self.sigma2, floor=self.floor, estimator=self.estimator(grid.dx))


def _check(value, name: str, ok, allowed: str) -> None:
    """Raise :class:`InputError` unless ``value`` is a finite number satisfying ``ok``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(name, value, allowed) from None
    if isinstance(value, bool) or not math.isfinite(v) or not ok(v):
        raise InputError(name, value, allowed)
