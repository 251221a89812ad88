"""Sampling strategies behind one interface, and the paper's two-stage sampler (III-C).

Every strategy implements :class:`Sampler`: ``propose(map, position, level, rng) -> (x, y)``,
the centre of the cell to sample next. ``level`` is in kg m-3; comparisons are in log10
(SPEC decision 1). Strategies are created by name with :func:`make_sampler`.

The two-stage sampler (:class:`TwoStageSampler`) is built from pluggable parts:

- an :class:`~nbtrack.mapping.Estimator` giving each cell's mean and variance (the map's own,
  i.e. the paper's impact-area reading, unless given);
- a :class:`CandidateScore` ranking the cells of the action area for stage 1 (the paper: the
  variance, eq. 15);
- stage 2, the candidate whose estimate is closest to the level (eq. 16).

Ties are broken with the caller's seeded RNG, never by array order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Callable, Protocol

import numpy as np

from ..errors import InputError
from ..mapping.estimate import cell_index
from ..mapping import CellStats, Estimator, ProbabilisticMap, Window
from .params import SamplingParams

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


def variance_score(stats: CellStats, level_log10: float, own_cell: tuple[int, int]) -> np.ndarray:
    """The paper's stage 1 (eq. 15): the cell's variance (infinity where nothing is known)."""
    return stats.var


@dataclass(frozen=True)
class Proposal:
    """A two-stage decision, for inspection: the point, its cell, the stage-1 candidates (flat window indices)."""

    x: float
    y: float
    cell: tuple[int, int]
    candidates: np.ndarray
    stats: CellStats


class TwoStageSampler:
    """Two-stage adaptive sampler (III-C): n_c best-scored cells of the action area, then the level-closest.

    Parameters
    ----------
    params:
        ``d_act`` and ``n_c`` for the two stages.
    score:
        Stage-1 ranking, :func:`variance_score` for the paper.
    estimator:
        Cell estimates as a factory ``cell size (m) -> Estimator`` (built once per cell size);
        ``None`` uses the map's own estimator.
    name:
        Registry name, for reports.
    """

    def __init__(self, params: SamplingParams = SamplingParams(), score: CandidateScore = variance_score,
                 estimator: Callable[[float], Estimator] | None = None, name: str = "paper"):
        self.params = params
        self.score = score
        self.estimator = estimator
        self.name = name
        self._estimators: dict[float, Estimator] = {}

    def estimator_for(self, map: ProbabilisticMap) -> Estimator:
        """The estimator this sampler uses on ``map``'s cells."""
        if self.estimator is None:
            return map.estimator
        dx = map.grid.dx
        if dx not in self._estimators:
            self._estimators[dx] = self.estimator(dx)
        return self._estimators[dx]

    def select(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> Proposal:
        """Run both stages and return the full decision."""
        level_log10 = _level_log10(level)
        x, y = float(position[0]), float(position[1])
        window = Window.around(map.grid, x, y, self.params.d_act)  # eq. 15
        stats = map.stats(window, self.estimator_for(map))
        own = cell_index(map.grid, x, y)
        score = self.stage1(map, stats, level_log10, own)
        cand = top_k_random_ties(score, self.params.n_c, rng)  # stage 1
        gap = np.abs(stats.mean.ravel()[cand] - level_log10)  # eq. 16
        pick = int(cand[random_argmin(gap, rng)])  # stage 2
        return _proposal(map, window, pick, cand, stats)

    def stage1(self, map: ProbabilisticMap, stats: CellStats, level_log10: float, own: tuple[int, int]) -> np.ndarray:
        """Stage-1 scores of the window's cells, flat (``score``; subclasses may also use the map)."""
        return np.asarray(self.score(stats, level_log10, own), dtype=float).ravel()

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """Next sampling point (cell centre, m)."""
        p = self.select(map, position, level, rng)
        return (p.x, p.y)


class RandomSampler:
    """Baseline: a uniformly random cell of the action area (eq. 15 square), ignoring the map."""

    def __init__(self, params: SamplingParams = SamplingParams(), name: str = "random"):
        self.params = params
        self.name = name

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """A random cell centre within ``+-d_act`` of ``position``, m."""
        window = Window.around(map.grid, float(position[0]), float(position[1]), self.params.d_act)
        rows, cols = window.shape
        k = int(rng.integers(rows * cols))
        x, y = map.grid.centre_of(window.iy0 + k // cols, window.ix0 + k % cols)
        return (float(x), float(y))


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


def _level_log10(level: float) -> float:
    """A level in kg m-3 as log10, validated."""
    if not (math.isfinite(level) and level > 0):
        raise InputError("level", level, "a concentration level > 0 kg m-3")
    return math.log10(level)


def _proposal(map: ProbabilisticMap, window: Window, flat: int, cand: np.ndarray, stats: CellStats) -> Proposal:
    """The proposal for flat window index ``flat``."""
    cols = window.shape[1]
    iy, ix = window.iy0 + flat // cols, window.ix0 + flat % cols
    x, y = map.grid.centre_of(iy, ix)
    return Proposal(float(x), float(y), (int(iy), int(ix)), cand, stats)


def _paper(params: SamplingParams, weighting: str | None = None, name: str = "paper") -> Sampler:
    """The paper's sampler as printed: impact-area estimate (``params.weighting``), variance first."""
    p = params if weighting is None else replace(params, weighting=weighting)
    return TwoStageSampler(p, variance_score, p.estimator, name)


def _random(params: SamplingParams) -> Sampler:
    return RandomSampler(params, "random")


from .baselines import BASELINES  # noqa: E402 -- after the classes the baselines build on
from .tracking import TRACKING  # noqa: E402 -- issue 4's tracking samplers (sampling/tracking.py)
from .escort import ESCORT  # noqa: E402 -- team escort for long outer contours (sampling/escort.py)

#: Named strategies: name -> factory(params). ``paper`` uses ``params.weighting`` (literal by
#: default); ``paper-decay`` and ``paper-gaussian`` are the other readings of SPEC decision 3.
SAMPLERS: MappingProxyType[str, Callable[[SamplingParams], Sampler]] = MappingProxyType(
    {
        "paper": _paper,
        "paper-decay": lambda p: _paper(p, "decay", "paper-decay"),
        "paper-gaussian": lambda p: _paper(p, "gaussian", "paper-gaussian"),
        "random": _random,
        **BASELINES,  # straddle, lawnmower, follower (sampling/baselines.py)
        **TRACKING,  # linear, linear-straddle, track-noage, track (sampling/tracking.py)
        **ESCORT,  # track-escort (sampling/escort.py)
    }
)


def make_sampler(name: str, params: SamplingParams = SamplingParams()) -> Sampler:
    """The strategy registered as ``name`` (see :data:`SAMPLERS`) with ``params``."""
    if name not in SAMPLERS:
        raise InputError("sampler", name, f"one of {sorted(SAMPLERS)}")
    return SAMPLERS[name](params)
