"""The paper's two-stage adaptive sampler (III-C) and the uniformly random baseline.

The two-stage sampler (:class:`TwoStageSampler`) is built from pluggable parts:

- an :class:`~nbtrack.mapping.Estimator` giving each cell's mean and variance (the map's own,
  i.e. the paper's impact-area reading, unless given);
- a :class:`~nbtrack.sampling.base.CandidateScore` ranking the cells of the action area for
  stage 1 (the paper: the variance, eq. 15);
- stage 2, the candidate whose estimate is closest to the level (eq. 16).

Registered here: ``paper`` (the sampler as printed, ``sampling.weighting`` as the impact-area
reading, literal by default), ``paper-decay`` and ``paper-gaussian`` (the other readings of SPEC
decision 3), ``random``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import Sampling
from .. import levels
from ..mapping import CellStats, Estimator, ProbabilisticMap, Window
from ..mapping.estimate import cell_index
from .base import CandidateScore, Sampler, impact_estimator, random_argmin, register, top_k_random_ties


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

    def __init__(self, params: Sampling = Sampling(), score: CandidateScore = variance_score,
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
        level_log10 = levels.level_log10(level)
        x, y = float(position[0]), float(position[1])
        window = Window.around(map.grid, x, y, self.params.action_range)  # eq. 15
        stats = map.stats(window, self.estimator_for(map))
        own = cell_index(map.grid, x, y)
        score = self.stage1(map, stats, level_log10, own)
        cand = top_k_random_ties(score, self.params.n_candidates, rng)  # stage 1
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

    def __init__(self, params: Sampling = Sampling(), name: str = "random"):
        self.params = params
        self.name = name

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """A random cell centre within ``+-d_act`` of ``position``, m."""
        window = Window.around(map.grid, float(position[0]), float(position[1]), self.params.action_range)
        rows, cols = window.shape
        k = int(rng.integers(rows * cols))
        x, y = map.grid.centre_of(window.iy0 + k // cols, window.ix0 + k % cols)
        return (float(x), float(y))


def _proposal(map: ProbabilisticMap, window: Window, flat: int, cand: np.ndarray, stats: CellStats) -> Proposal:
    """The proposal for flat window index ``flat``."""
    cols = window.shape[1]
    iy, ix = window.iy0 + flat // cols, window.ix0 + flat % cols
    x, y = map.grid.centre_of(iy, ix)
    return Proposal(float(x), float(y), (int(iy), int(ix)), cand, stats)


def _paper(params: Sampling, weighting: str | None = None, name: str = "paper") -> Sampler:
    """The paper's sampler as printed: impact-area estimate (``params.weighting``), variance first."""
    p = params if weighting is None else params.model_copy(update={"weighting": weighting})
    return TwoStageSampler(p, variance_score, lambda dx: impact_estimator(p, dx), name)


def _random(params: Sampling) -> Sampler:
    return RandomSampler(params, "random")


register("paper", _paper)
register("paper-decay", lambda p: _paper(p, "decay", "paper-decay"))
register("paper-gaussian", lambda p: _paper(p, "gaussian", "paper-gaussian"))
register("random", _random)
