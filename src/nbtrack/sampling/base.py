"""What every sampling strategy shares: the interface, the registry, the team context, ties.

Every strategy implements :class:`Sampler`: ``propose(map, position, level, rng) -> (x, y)``,
the centre of the cell to sample next. ``level`` is in kg m-3; comparisons are in log10
(SPEC decision 1). Strategies register a factory ``Sampling -> Sampler`` under a name
(:func:`register`); :func:`make_sampler` builds one by name. The strategy modules
(:mod:`~nbtrack.sampling.two_stage`, :mod:`~nbtrack.sampling.baselines`,
:mod:`~nbtrack.sampling.track`, :mod:`~nbtrack.sampling.escort`) import this module, never the
other way round; importing :mod:`nbtrack.sampling` registers them all.

Ties are broken with the caller's seeded RNG, never by array order (SPEC decision 3).

Team context: strategies that need to know their place in the team have a ``bind(team)``
method taking a :class:`TeamContext`; :func:`bind_team` calls it where present and is a no-op
for every other sampler, so the :class:`Sampler` protocol itself stays minimal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Callable, Protocol

import numpy as np

from ..config import Control, Sampling
from ..errors import InputError
from ..grid import Grid
from ..mapping import CellStats, ImpactAreaEstimator, ProbabilisticMap, half_width_cells, make_kernel
from ..mapping.frame import PlumeFrame

#: Scores (stage 1) or distances (stage 2) closer than this are ties, in their own units.
TIE_TOL = 1e-9


class Sampler(Protocol):
    """A sampling strategy: where a vehicle should take its next sample."""

    name: str

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """Next sampling point ``(x, y)`` in m (a cell centre) for a vehicle at ``position`` tracking ``level`` kg m-3."""
        ...


class CandidateScore(Protocol):
    """Stage-1 ranking: higher is a better candidate. Returns an array of ``stats.window.shape``."""

    def __call__(self, stats: CellStats, level_log10: float, own_cell: tuple[int, int]) -> np.ndarray:
        ...


# --- the registry -------------------------------------------------------------------------
_FACTORIES: dict[str, Callable[[Sampling], Sampler]] = {}

#: Named strategies: name -> factory(sampling section). Filled by the strategy modules.
SAMPLERS: MappingProxyType[str, Callable[[Sampling], Sampler]] = MappingProxyType(_FACTORIES)


def register(name: str, factory: Callable[[Sampling], Sampler]) -> None:
    """Make ``factory`` available as strategy ``name`` (a name is registered once)."""
    if name in _FACTORIES and _FACTORIES[name] is not factory:
        raise ValueError(f"sampling strategy {name!r} is registered twice")
    _FACTORIES[name] = factory


def make_sampler(name: str, sampling: Sampling = Sampling()) -> Sampler:
    """The strategy registered as ``name`` (see :data:`SAMPLERS`) with the ``sampling`` section."""
    if name not in SAMPLERS:
        raise InputError("sampling.strategy", name, f"one of {sorted(SAMPLERS)}")
    return SAMPLERS[name](sampling)


# --- maps and estimates of a sampling section ------------------------------------------------
def impact_estimator(sampling: Sampling, dx: float) -> ImpactAreaEstimator:
    """The impact-area estimator (eq. 14) of ``sampling`` on cells of ``dx`` m."""
    kernel = make_kernel(sampling.weighting, half_width_cells(sampling.impact_range, dx), sampling.correlation)
    return ImpactAreaEstimator(kernel)


def new_map(sampling: Sampling, grid: Grid, vehicle: int = 0, frame: PlumeFrame | None = None,
            process_noise: float | None = None) -> ProbabilisticMap:
    """An empty map for ``vehicle`` on ``grid`` with ``sampling``'s noise, floor and estimator, in the
    plume ``frame`` if given (``sampling.map_frame = "plume"``; the caller knows the source), forgetting
    at ``process_noise`` (default ``sampling.process_noise``; the vehicle's level's q)."""
    q = sampling.process_noise if process_noise is None else process_noise
    return ProbabilisticMap(grid, vehicle, sigma2=sampling.noise_variance, floor=sampling.floor,
                            estimator=impact_estimator(sampling, grid.dx), process_noise=q, frame=frame)


# --- the team ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class TeamContext:
    """What a team-aware strategy knows about the mission besides the map.

    Attributes
    ----------
    vehicle:
        This vehicle's index in the team, 0-based.
    n_vehicles:
        Team size.
    grid:
        The work area.
    duration:
        Mission length T_sim, s (``inf``: unknown).
    control:
        The controller's section: ``d_com`` (largest pair distance kept, m), ``v_max`` (m/s) and
        ``a_max`` (m/s^2) to estimate how far the team gets.
    levels:
        Every vehicle's assigned level, kg/m^3, by index (the mission plan; empty: unknown).
    """

    vehicle: int
    n_vehicles: int
    grid: Grid
    duration: float = math.inf
    control: Control = Control()
    levels: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if not (int(self.n_vehicles) == self.n_vehicles and self.n_vehicles >= 1):
            raise InputError("team.n_vehicles", self.n_vehicles, "an integer >= 1")
        if not (int(self.vehicle) == self.vehicle and 0 <= self.vehicle < self.n_vehicles):
            raise InputError("team.vehicle", self.vehicle, f"an integer in [0, {self.n_vehicles})")
        if not self.duration > 0:
            raise InputError("team.duration", self.duration, "a value > 0 s")


def bind_team(sampler: Sampler, team: TeamContext) -> Sampler:
    """Give ``sampler`` its team context if it takes one (has ``bind``); returns the sampler."""
    bind = getattr(sampler, "bind", None)
    if callable(bind):
        bind(team)
    return sampler


# --- ties ---------------------------------------------------------------------------------------
def top_k_random_ties(score: np.ndarray, k: int, rng: np.random.Generator, tol: float = TIE_TOL) -> np.ndarray:
    """Indices of ``k`` highest scores; among scores tied (within ``tol``, relative) at the cut, a random subset.

    The returned order is random too, so no later step can fall back on array order.
    """
    n = score.size
    if k >= n:
        return rng.permutation(n)
    order = np.argsort(-score, kind="stable")
    cut = score[order[k - 1]]
    near = _close(score, cut, tol)
    sure = np.flatnonzero((score > cut) & ~near)
    tied = np.flatnonzero(near)
    chosen = np.concatenate([sure, rng.choice(tied, size=k - sure.size, replace=False)])
    return rng.permutation(chosen)


def require_positive(section: str, obj, names) -> None:
    """Raise :class:`InputError` naming ``section.name`` unless each attribute ``names`` of ``obj``
    is a finite number > 0 (the validated fields of the samplers' parameter dataclasses)."""
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"{section}.{name}", v, "a finite number > 0")


def random_argmin(values: np.ndarray, rng: np.random.Generator, tol: float = TIE_TOL) -> int:
    """Index of the smallest value; a uniformly random one among those within ``tol`` (absolute) of it."""
    best = values.min()
    tied = np.flatnonzero(values <= best + tol) if math.isfinite(best) else np.flatnonzero(values == best)
    return int(tied[rng.integers(tied.size)])


def _close(values: np.ndarray, ref: float, tol: float) -> np.ndarray:
    """Where ``values`` equal ``ref`` within a relative ``tol`` (infinities only equal themselves)."""
    if not math.isfinite(ref):
        return values == ref
    return np.abs(values - ref) <= tol * max(abs(ref), 1e-300)
