"""Samplers that track their level (issue 4), in the paper's two-stage form (III-C).

Stage 1 still picks ``n_c`` candidates of the action area by an uncertainty score and stage 2
still takes the candidate whose estimate is closest to the level (eq. 16). What changes:

- the estimate carries direction: :class:`~nbtrack.mapping.gradient.LocalLinearEstimator`
  (a local plane per cell), so estimates extrapolate into unsampled cells;
- stage 1 ranks by *uncertainty about the level crossing* (:class:`CrossingScore`)::

      score_c = log U_c - 1/2 (delta_c / w)^2 - 1/2 (|mu_c - l| / gamma)^2
      delta_c = |mu_c - l| / max(|g_c|, g_min)

  ``U_c`` is the cell's uncertainty on a 0..1 scale. Default (``track``): ``1 - freshness_c``,
  with ``freshness_c = max_i k_i(c) exp(-age_i / tau)`` the kernel weight of the nearest recent
  sample -- "how long since this stretch was last visited". Option (``track-gain``,
  ``track-noage``): the Kalman gain ``K_c = var_c / (var_c + sigma^2)`` a new sample would get
  (1 where nothing is known, 1/2 on one fresh sample; the share of the cell's variance a sample
  would remove), which sums all visits rather than taking the latest. ``delta_c`` is the estimated distance (m) from
  the cell to the level's crossing along the local gradient, and ``exp(-delta^2 / 2w^2)`` the
  weight of "the contour runs through here"; the last factor weights closeness to the level in
  value (gamma = 0.03 decades): without it a cell on a steep slope far below the level looks as
  close as one on a flat stretch just below it (``delta`` divides by the gradient), and a
  vehicle climbing a plume's centreline (a ridge, where the plane fit extrapolates the side
  slopes to a crossing that is not there) gets trapped on the ridge's flanks. The product is the
  uncertainty weighted by closeness to the level. A vehicle on its contour therefore picks the unsampled contour ahead of
  it (the stretch behind has small U) and goes round; with forgetting it comes back on the next
  lap. Samples of teammates lower U as well, so vehicles on one level avoid each other's fresh
  stretches.
- approach: while every estimate of the action area is more than 0.5 decade from the level (the
  crossing is out of reach), ``delta`` means nothing -- ``gap / |g|`` over a faint tail 2-4
  decades below the level is dominated by the noise of the fitted slope, and a vehicle ranked by
  it circles in place -- so stage 1 is ``log U - |mu - l| / gamma`` over the cells not sampled
  recently (``U >= 0.5``, the own cell excluded): climb (or descend) the estimated slope, never
  re-sampling one spot. Without the exclusion a vehicle at the source's cliff, where plane fits
  across the discontinuity are poor, re-sampled its own cell for minutes.
- search: while no sample in reach is above the floor (nothing known about the plume), stage 1
  is ``log K`` minus the distance to the work area's centre per ``d_act``: fly into the
  interior, never over the same ground.
- spreading (:class:`Spread`, teams with several vehicles on one level): fresh trails alone do
  not separate vehicles on one level -- a follower sees the unvisited contour just beyond its
  leader inside its action area and leapfrogs it, so the pair moves as a pack (and, under the
  MPC, sits at the collision margin). So stage 1 subtracts ``A exp(-d_m / R)`` for each teammate
  ``m`` assigned the same level, ``d_m`` the distance from the cell to ``m``'s newest shared
  sample: the follower turns back, vehicles that meet reverse, and the team shuttles between
  meeting points like beads on a ring, every stretch still visited. While travelling (search or
  approach mode) *every* teammate repels: a team that starts together otherwise flies into the
  plume as one dense swarm, every pair coupled in the MPC. Two vehicles whose newest samples
  share a cell (the harness lets vehicles coincide; the MPC keeps them 20 m apart) see
  mirror-image penalties on one shared map and would choose alike for ever, so there only the
  one of higher index is repelled. (Yielding only to lower indices everywhere, as in
  prioritised planning, halves the mutual push: 24 vehicles then piled up at the source, 7-9
  within 120 m, pairs at 6 m.)
- the value gap at the grid's resolution (``cell_resolution``, :meth:`CrossingScore.value_scale`).
- search: while no sample in reach is above the floor (nothing known about the plume), stage 1
  is ``log K`` minus the distance to the work area's centre per ``d_act``: fly into the
  interior, never over the same ground.
- spreading (:class:`Spread`, teams with several vehicles on one level): stage 1 subtracts
  ``A exp(-d_m / R)`` for each teammate ``m`` assigned the same level, ``d_m`` the distance from
  the cell to ``m``'s newest shared sample (for *every* teammate while travelling, i.e. in search
  or approach mode: a team that starts together otherwise flies into the plume as one dense
  swarm, every pair coupled in the MPC). Two vehicles whose newest samples share a cell (the
  harness lets vehicles coincide; the MPC keeps them 20 m apart) see mirror-image penalties on
  one shared map and would make the same choice for ever, so there only the one of higher index
  is repelled. (Yielding only to lower indices everywhere, as in prioritised planning, halves
  the mutual push: 24 vehicles then piled up at the source, 7-9 within 120 m, pairs at 6 m.) Fresh trails alone do not separate such vehicles: a
  follower sees the unvisited contour just beyond its leader inside its action area and
  leapfrogs it, so the pair moves as a pack (and, under the MPC, sits at the collision margin).
  The repulsion turns the follower back; vehicles that meet reverse, so the team shuttles
  between meeting points like beads on a ring and every stretch keeps being visited.

Strategies (registered in :data:`nbtrack.sampling.SAMPLERS`): see the end of this module.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config import Sampling
from ..errors import InputError
from ..levels import ON_LEVEL_DECADES
from ..mapping import CellStats, ProbabilisticMap, Window
from ..mapping.gradient import LocalLinearEstimator
from .base import Sampler, TeamContext, register
from .two_stage import TwoStageSampler, variance_score

#: Closeness width w of the crossing score, m.
DEFAULT_WIDTH_M = 20.0
#: Smallest gradient magnitude used for delta, log10 units per m (~7x the noise slope of two
#: samples 100 m apart with sigma = 0.01; the default plume's 1e-7 contour has ~1e-3 and more).
DEFAULT_G_MIN = 1e-3
#: Value-gap scale gamma of the crossing score, log10 units (~3 sigma of the noise; tuned on seeds 0-4).
DEFAULT_GAP_DECADES = 0.03
#: Freshness value band of ``track`` (``inf``: every sample is a visit). A band of 0.5 decades
#: (teammates' samples of other levels would not count) was tried and dropped: at the source's
#: cliff no sample matches the cells' plane estimate, so the tip never looked visited and a
#: vehicle stayed there (held-out seed 102 of the default plume, 1e-7: on-level 0.14).
DEFAULT_VALUE_BAND = math.inf
#: Forgetting time constant of the default tracker, s.
DEFAULT_TAU_S = 1800.0
#: A sample counts as "seeing the plume" when it is this far above the floor, log10 units.
PLUME_SEEN_DECADES = 0.5
#: Floor of the recency uncertainty ``1 - freshness`` (a just-sampled cell), so its log is finite.
MIN_UNCERTAINTY = 0.02
#: Approach mode when every estimate of the action area is this far from the level, decades.
APPROACH_DECADES = 0.5
#: In approach mode only cells with at least this uncertainty (not just sampled) are candidates.
APPROACH_MIN_UNCERTAINTY = 0.5
#: Repulsion of same-level teammates (:class:`Spread`): length R, m, and weight A, log units. A
#: is ~2x the log range of the recency uncertainty (log 0.02 = -3.9), so a teammate within ~R
#: outweighs an unvisited stretch; R ~ 3 d_act makes the pull across one action area ~3.
DEFAULT_SPREAD_M = 300.0
DEFAULT_SPREAD_WEIGHT = 8.0
#: Short-range part of the repulsion: length, m, and weight, log units. Teams larger than the
#: MPC's n_max otherwise climb the same ridge as a pack, and a knot of more than n_max vehicles
#: within ~70 m is beyond what each vehicle's MPC (n_max - 1 neighbours) can keep apart
#: (README, "Safety above n_max"). 30 outweighs any other stage-1 difference within ~50 m.
DEFAULT_CLOSE_M = 50.0
DEFAULT_CLOSE_WEIGHT = 30.0
#: A teammate's newest sample older than this (relative to this vehicle's own newest) is ignored, s.
SPREAD_MAX_AGE_S = 300.0
#: Straddle weight of the second prototype (SPEC decision 3): beta * sigma - |mu - l|.
PROTOTYPE_BETA = 3.0


def kalman_gain(precision: np.ndarray, sigma2: float) -> np.ndarray:
    """Gain ``var / (var + sigma^2) = 1 / (1 + sigma^2 P)`` of a new sample per cell (1 if unknown)."""
    return 1.0 / (1.0 + sigma2 * precision)


def crossing_distance(stats: CellStats, level_log10: float, g_min: float) -> np.ndarray:
    """Estimated distance from each cell to the level's crossing, m: ``|mu - l| / max(|g|, g_min)``."""
    g = np.hypot(stats.grad_x, stats.grad_y) if hasattr(stats, "grad_x") else 0.0
    return np.abs(stats.mean - level_log10) / np.maximum(g, g_min)


@dataclass(frozen=True)
class CrossingScore:
    """Stage 1: ``log U - (delta / w)^2 / 2 - (|mu - l| / gamma)^2 / 2`` (module doc).

    ``sigma2`` is the noise variance (log10 units)^2, ``width_m`` is w, ``g_min`` in log10
    units per m, ``gap_decades`` is gamma (``inf`` drops the value-gap factor). Needs :class:`~nbtrack.mapping.gradient.GradientStats` for ``delta``
    (plain :class:`CellStats` use ``g_min``). When every estimate of the window is more than
    ``approach_decades`` from the level, the *approach* score ``log U - |mu - l| / gamma`` is used
    instead, over the cells not just sampled (U >= :data:`APPROACH_MIN_UNCERTAINTY`, own cell
    excluded) -- module doc.
    """

    sigma2: float
    width_m: float = DEFAULT_WIDTH_M
    g_min: float = DEFAULT_G_MIN
    recency: bool = False
    gap_decades: float = DEFAULT_GAP_DECADES
    approach_decades: float = math.inf
    cell_resolution: bool = False

    def __call__(self, stats: CellStats, level_log10: float, own_cell: tuple[int, int]) -> np.ndarray:
        """Score per cell of ``stats.window`` (higher is better)."""
        gap = np.abs(stats.mean - level_log10) / self.value_scale(stats)
        if self.approaching(stats, level_log10):
            u = self.uncertainty(stats)
            score = np.where(u >= APPROACH_MIN_UNCERTAINTY, np.log(u) - gap, -np.inf)
            score[own_cell[0] - stats.window.iy0, own_cell[1] - stats.window.ix0] = -np.inf
            return score
        delta = crossing_distance(stats, level_log10, self.g_min)
        return np.log(self.uncertainty(stats)) - 0.5 * (delta / self.width_m) ** 2 - 0.5 * gap**2

    def value_scale(self, stats: CellStats):
        """gamma; with ``cell_resolution``, at least the change of the estimate across half a cell,
        ``|g| dx / 2`` (capped at the on-level band, 0.25 decade), decades.

        Where the slope is a cliff (the plume's edge at the source: from the floor to 1e-5 within
        a cell or two) no cell centre lies within gamma of the level; without this the stretch
        of cells that happen to be close holds the vehicle: held-out mission seed 5, whose 1e-7
        vehicle shuttled over 60 m at the source for 5.5 h.
        """
        if not self.cell_resolution or getattr(stats, "grad_x", None) is None:
            return self.gap_decades
        half_cell = np.hypot(stats.grad_x, stats.grad_y) * (stats.dx / 2)
        return np.maximum(self.gap_decades, np.minimum(half_cell, ON_LEVEL_DECADES))

    def approaching(self, stats: CellStats, level_log10: float) -> bool:
        """True when every estimate of the window is more than ``approach_decades`` from the level."""
        return bool(np.min(np.abs(stats.mean - level_log10)) > self.approach_decades)

    def uncertainty(self, stats: CellStats) -> np.ndarray:
        """K (Kalman gain) or, with ``recency``, ``1 - freshness`` (floored at :data:`MIN_UNCERTAINTY`)."""
        if self.recency and getattr(stats, "freshness", None) is not None:
            return np.maximum(1.0 - stats.freshness, MIN_UNCERTAINTY)
        return kalman_gain(stats.precision, self.sigma2)


@dataclass(frozen=True)
class StraddleScore:
    """The second prototype's stage 1: ``beta * sigma - |mu - l|``, the vehicle's own cell excluded."""

    beta: float = PROTOTYPE_BETA

    def __call__(self, stats: CellStats, level_log10: float, own_cell: tuple[int, int]) -> np.ndarray:
        score = self.beta * np.sqrt(stats.var) - np.abs(stats.mean - level_log10)
        w = stats.window
        score[own_cell[0] - w.iy0, own_cell[1] - w.ix0] = -np.inf
        return score


@dataclass(frozen=True)
class Spread:
    """Repulsion of teammates (module doc): ``-sum_m (A exp(-d_m / R) + A_c exp(-d_m / R_c))``.

    ``radius_m`` is R (m), ``weight`` is A (log units of the stage-1 score); ``close_radius_m``
    R_c (m) and ``close_weight`` A_c (log units, 0 turns it off) are a short-range part that
    keeps packs of teammates from forming; ``max_age_s`` (s) drops a teammate whose newest
    sample is that much older than this vehicle's own newest (out of reach: where it is now is
    unknown).
    """

    radius_m: float = DEFAULT_SPREAD_M
    weight: float = DEFAULT_SPREAD_WEIGHT
    max_age_s: float = SPREAD_MAX_AGE_S
    close_radius_m: float = DEFAULT_CLOSE_M
    close_weight: float = DEFAULT_CLOSE_WEIGHT

    def __post_init__(self) -> None:
        for name in ("radius_m", "weight", "max_age_s", "close_radius_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"spread.{name}", v, "a finite number > 0")
        v = self.close_weight
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError("spread.close_weight", v, "a finite number >= 0")

    def mates(self, map: ProbabilisticMap, team: TeamContext, level_log10: float | None) -> np.ndarray:
        """Newest known positions (k, 2), m, of the teammates assigned the level
        ``10**level_log10`` (``None``: of every level); a teammate of higher index whose newest
        sample lies in this vehicle's own newest sample's cell is left out (it yields)."""
        own = map.last_seen(team.vehicle)
        now = own[0] if own is not None else -math.inf
        out = []
        for v, lv in enumerate(team.levels):
            same = level_log10 is None or abs(math.log10(lv) - level_log10) < 1e-9
            seen = map.last_seen(v) if v != team.vehicle and same else None
            if seen is None or seen[0] < now - self.max_age_s:
                continue
            if v > team.vehicle and own is not None and max(abs(seen[1] - own[1]), abs(seen[2] - own[2])) < map.grid.dx / 2:
                continue  # one spot, one shared map: mirror-image choices unless one yields
            out.append(seen[1:])
        return np.asarray(out, dtype=float).reshape(-1, 2)

    def penalty(self, map: ProbabilisticMap, window: Window, mates: np.ndarray) -> np.ndarray:
        """``-sum_m (A exp(-d_m / R) + A_c exp(-d_m / R_c))`` over ``window``'s cells (its
        shape), log units."""
        g = map.grid
        ys, xs = g.y[window.iy0:window.iy1], g.x[window.ix0:window.ix1]
        out = np.zeros((ys.size, xs.size))
        for mx, my in mates:
            d = np.hypot(ys[:, None] - my, xs[None, :] - mx)
            out -= self.weight * np.exp(-d / self.radius_m) + self.close_weight * np.exp(-d / self.close_radius_m)
        return out


class TrackingSampler(TwoStageSampler):
    """The two-stage sampler with a search mode while the plume has not been seen (module doc).

    Parameters are those of :class:`TwoStageSampler`; ``search`` turns the search mode on;
    ``spread`` (a :class:`Spread`, or None) repels teammates on the same level once the team is
    bound (:meth:`bind`; a sampler that knows no team behaves as without it).
    """

    def __init__(self, params: Sampling, score, estimator, name: str, search: bool = True,
                 spread: Spread | None = None):
        super().__init__(params, score, estimator, name)
        self.search = search
        self.spread = spread
        self.team: TeamContext | None = None

    def bind(self, team: TeamContext) -> None:
        """Take the team context (which teammates share this vehicle's level)."""
        self.team = team

    def stage1(self, map: ProbabilisticMap, stats: CellStats, level_log10: float, own: tuple[int, int]) -> np.ndarray:
        """The score's ranking (search mode: ``log K - dist(cell, area centre) / d_act``), spread:
        while tracking, away from teammates on the same level; while travelling (search or
        approach mode), away from every teammate."""
        searching = self.search and not np.any(stats.mean > stats_prior(stats, map) + PLUME_SEEN_DECADES)
        score = self._search_score(map, stats) if searching else super().stage1(map, stats, level_log10, own)
        if self.spread is None or self.team is None or len(self.team.levels) != self.team.n_vehicles:
            return score
        approaching = getattr(self.score, "approaching", None)
        travelling = searching or (approaching is not None and approaching(stats, level_log10))
        mates = self.spread.mates(map, self.team, None if travelling else level_log10)
        if mates.size == 0:
            return score
        return score + self.spread.penalty(map, stats.window, mates).ravel()

    def _search_score(self, map: ProbabilisticMap, stats: CellStats) -> np.ndarray:
        """``log K - dist(cell, work-area centre) / d_act`` (flat)."""
        g, w = map.grid, stats.window
        cy, cx = (g.ymin + g.ymax) / 2, (g.xmin + g.xmax) / 2
        ys, xs = g.y[w.iy0:w.iy1], g.x[w.ix0:w.ix1]
        dist = np.hypot(ys[:, None] - cy, xs[None, :] - cx)
        score = np.log(kalman_gain(stats.precision, map.sigma2)) - dist / self.params.action_range
        return score.ravel()


def stats_prior(stats: CellStats, map: ProbabilisticMap) -> float:
    """The prior mean (log10 floor) of ``stats``."""
    return float(getattr(stats, "prior_mean", map.prior_mean))


#: Kernel length scale of the trackers' local-linear estimate, m (tuned on seeds 0-4: 35 m).
TRACK_LENGTH_M = 35.0


def _estimator(tau_s: float = math.inf, length_m: float = TRACK_LENGTH_M, **kw):
    """Factory ``dx -> LocalLinearEstimator`` with the given forgetting and kernel settings."""
    return lambda dx: LocalLinearEstimator(dx, length_m=length_m, tau_s=tau_s, **kw)


def make_linear(params: Sampling) -> Sampler:
    """``linear``: the paper's variance-first stage 1 on local-linear estimates (first prototype)."""
    return TwoStageSampler(params, variance_score, _estimator(), "linear")


def make_linear_straddle(params: Sampling) -> Sampler:
    """``linear-straddle``: ``3 sigma - |mu - l|`` (own cell excluded) on local-linear estimates (second prototype)."""
    return TwoStageSampler(params, StraddleScore(), _estimator(), "linear-straddle")


def make_track(params: Sampling, tau_s: float = DEFAULT_TAU_S, width_m: float = DEFAULT_WIDTH_M,
               recency: bool = True, name: str = "track", spread: Spread | None = Spread(),
               approach_decades: float = APPROACH_DECADES, cell_resolution: bool = True) -> Sampler:
    """``track``: crossing score on local-linear estimates with forgetting ``tau_s``, search mode,
    same-level teammates spread (``spread=None``: not), approach mode beyond ``approach_decades``
    (``inf``: never)."""
    score = CrossingScore(params.noise_variance, width_m, recency=recency, approach_decades=approach_decades,
                          cell_resolution=cell_resolution)
    estimator = _estimator(tau_s, value_band=DEFAULT_VALUE_BAND if recency else math.inf)
    return TrackingSampler(params, score, estimator, name, spread=spread)


#: The tracking strategies, registered by name:
#:
#: - ``linear``: local-linear estimate, paper stage 1 (variance) -- estimates with direction only;
#: - ``linear-straddle``: + the second prototype's straddle stage 1;
#: - ``track-noage``: crossing score with the Kalman gain K as uncertainty, no forgetting;
#: - ``track-gain``: the same with forgetting (tau = 30 min);
#: - ``track`` (the default): uncertainty ``1 - freshness`` (how recently the neighbourhood was
#:   last visited, forgetting tau = 30 min): goes round and comes back; approach mode far from
#:   the level; teammates on the same level repel (:class:`Spread`);
#: - ``track-noapproach``: ``track`` without the approach mode;
#: - ``track-nospread``: ``track`` without the repulsion (what sharing alone does).
for _name, _factory in {
    "linear": make_linear,
    "linear-straddle": make_linear_straddle,
    "track-noage": lambda p: make_track(p, math.inf, recency=False, name="track-noage"),
    "track-gain": lambda p: make_track(p, recency=False, name="track-gain"),
    "track": make_track,
    "track-nospread": lambda p: make_track(p, name="track-nospread", spread=None),
    "track-noapproach": lambda p: make_track(p, name="track-noapproach", approach_decades=math.inf),
}.items():
    register(_name, _factory)
