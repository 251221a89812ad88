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
  is ``log K`` minus the distance to a target per ``d_act``: the work area's centre, then a
  teammate's sighting or the nearest unvisited ground (:mod:`~nbtrack.sampling.search`); never
  over the same ground.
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
  is ``log K`` minus the distance to a target per ``d_act``: the work area's centre, then a
  teammate's sighting or the nearest unvisited ground (:mod:`~nbtrack.sampling.search`); never
  over the same ground.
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
from ..mapping.estimate import cell_index
from ..mapping.gradient import LocalLinearEstimator
from .base import Sampler, TeamContext, random_argmin, register, require_positive
from .search import AreaSearch
from .two_stage import Proposal, TwoStageSampler, variance_score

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
#: (docs/performance.md, "Safety above n_max"). 30 outweighs any other stage-1 difference within ~50 m.
DEFAULT_CLOSE_M = 50.0
DEFAULT_CLOSE_WEIGHT = 30.0
#: A teammate's newest sample older than this (relative to this vehicle's own newest) is ignored, s.
SPREAD_MAX_AGE_S = 300.0
#: The climb (:class:`Climb`, issue 20): longest step, m (2 d_act: reachable at 10 m/s well
#: inside the 25 s point lifetime), kernel length of its wide plane fit, m, smallest slope it
#: follows, log10 units per m (~5x the standard error of a slope fitted over ~400 m with
#: sigma = 0.01), zigzag angle off the slope, degrees, and the share of the estimated distance to
#: the crossing a step may take.
CLIMB_STEP_M = 180.0
CLIMB_LENGTH_M = 150.0
CLIMB_G_MIN = 5e-5
CLIMB_ZIGZAG_DEG = 20.0
#: Weight of the climb's momentum (the direction of the vehicle's last ``CLIMB_MEMORY`` own samples):
#: off (tuning seeds 0-49: with the step across a line of samples it no longer helps, docs/tracking.md).
CLIMB_MOMENTUM = 0.0
CLIMB_MEMORY = 4
#: Spread across the line of the last ``CLIMB_MEMORY`` own samples, as a share of d_act, below which
#: the climb steps across that line (:meth:`Climb.across_line`).
CLIMB_ACROSS_SHARE = 0.15
CLIMB_REACH_SHARE = 0.7
#: The climb gives way to the approach mode where its pick lies this close to one of the vehicle's
#: own earlier samples, m (:meth:`Climb.revisits`; 0: never).
CLIMB_REVISIT_M = 45.0
#: Smallest share of the climb's heading left along the border once the components that would
#: leave the work area are removed; below it the slope leaves the area and the climb stops.
CLIMB_BORDER_SHARE = 0.05
#: ``track-climb``'s approach mode also where every cell's estimated crossing is farther than this, m (d_act).
CLIMB_APPROACH_M = 90.0
#: ``track-climb``'s longest tracking step, in on-level bands ``ON_LEVEL_DECADES / |g|`` of the own
#: cell's slope (m), never under :data:`TRACK_MIN_STEP_M` (:meth:`CrossingScore.step_limit`).
CLIMB_STEP_BANDS = 2.0
#: ... applied only where the own cell's slope is at least this, log10 units per m (bands narrower
#: than 2 x 0.25 / 0.008 = 62.5 m; 0: wherever the limit is shorter than d_act, as before). Tuning
#: seeds 0-49: 6.5 h 1e-7 coverage >= 0.95 on 46 -> 50 of 50 (docs/tracking.md, "fourth round").
CLIMB_STEP_MIN_SLOPE = 0.008
TRACK_MIN_STEP_M = 20.0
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
    approach_m: float = math.inf
    step_bands: float = math.inf
    step_min_slope: float = 0.0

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

    def step_limit(self, stats: CellStats, level_log10: float, own_cell: tuple[int, int], score: np.ndarray,
                   newest: float | None) -> np.ndarray:
        """``score`` (flat) with the cells farther from the own cell than ``max(TRACK_MIN_STEP_M,
        step_bands * ON_LEVEL_DECADES / |g|)`` (m; ``|g|`` the own cell's fitted slope) at -inf,
        where the vehicle's newest own sample ``newest`` (log10) is on the level (within
        ``ON_LEVEL_DECADES``), the window is tracked (not the approach mode) and ``|g|`` is at
        least ``step_min_slope`` (log10 units per m).

        A pick ahead on the contour is a plane's extrapolation from the samples behind; its error
        across the contour grows with the step (the contour curves, the 35 m fit's slope is off)
        while the on-level band (+-0.25 decade) is ``2 x 0.25 / |g|`` m wide. On the tuning seeds
        (0-49, 10^-7, after first reach) picks on slopes of 3e-3 decade/m and more were off the
        level 3 % of the time 10 m from the nearest earlier sample and 51 % 60-100 m from it; 82 %
        of the off-level samples lay within 1 km of the source, where the plume is narrow and steep
        (docs/tracking.md, "Issue 20, third round"). Where the newest sample is off the level (in
        the cusp at the source, where the 35 m fits miss the cliff and still read "on the level")
        the limit is not applied: there it held vehicles for hundreds of samples.
        Where the slope is moderate (``|g|`` below ``step_min_slope``, limits of 62.5-90 m for
        0.008) the limit is not applied either: on the way into a source's cusp (slopes of
        0.006-0.011) the vehicle zigzagged across the contour within the limit until its whole
        neighbourhood was sampled and then turned back, so it never went round the contour's end at
        the source (tuning plume 33, 1e-7: 6.5 h coverage 0.921 with the limit there, 0.963 without;
        docs/tracking.md, "fourth round").
        ``inf`` (``track``): no limit."""
        if (not math.isfinite(self.step_bands) or getattr(stats, "grad_x", None) is None or newest is None
                or abs(newest - level_log10) > ON_LEVEL_DECADES or self.approaching(stats, level_log10)):
            return score
        w = stats.window
        oy, ox = own_cell[0] - w.iy0, own_cell[1] - w.ix0
        slope = math.hypot(float(stats.grad_x[oy, ox]), float(stats.grad_y[oy, ox]))
        if slope < self.step_min_slope:
            return score
        reach = max(TRACK_MIN_STEP_M, self.step_bands * ON_LEVEL_DECADES / max(slope, 1e-12))
        iy, ix = np.indices(w.shape)
        return np.where((stats.dx * np.hypot(iy - oy, ix - ox) <= reach).ravel(), score, -np.inf)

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
        """True when every estimate of the window is more than ``approach_decades`` from the level,
        or (with ``approach_m`` finite) every cell's estimated distance to the crossing ``delta`` is
        more than ``approach_m`` (m): the crossing lies beyond the action area.

        The second test (``track-climb``): within 0.5 decade of the level but ~100 m from it, on a
        plateau of the 35 m fits next to a cliff plume's source, every cell's score is dominated
        by its value gap (0.3-0.4 decade, ~80 log units) and the cells next to the vehicle's own
        samples win; tuning plume 34 (cliff, 10^-5) sampled one cell 94 times in 210 s."""
        if np.min(np.abs(stats.mean - level_log10)) > self.approach_decades:
            return True
        return bool(math.isfinite(self.approach_m)
                    and np.min(crossing_distance(stats, level_log10, self.g_min)) > self.approach_m)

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
        require_positive("spread", self, ("radius_m", "weight", "max_age_s", "close_radius_m"))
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


@dataclass(frozen=True)
class Climb:
    """Climb (or descend) towards a level far out of reach along a wide plane fit (issue 20).

    In a faint tail 2-4 decades below the level, or on a plume's centreline (a ridge), the
    approach mode's +-d_act steps over 35 m plane fits zigzag: on the family's long plumes
    the climb to 1e-6 / 1e-5 took ~2400-2700 s. Here, while the own cell's estimate from a plane
    fitted with a wide kernel (``length_m``, reach 3 l) is more than ``approach_decades`` from the
    level and its slope is at least ``g_min``, the step aims at

        a = p + L R(+-zigzag) s g / |g|,   L = clip(share |mu - l| / |g|, d_act, step_m)

    (``s`` = +1 below the level, -1 above; the side of the zigzag alternates with the number of
    samples in the map, so the fit stays two-dimensional across a ridge and the vehicle climbs
    along it). Stage 1 takes the ``n_c`` cells nearest ``a``, stage 2 the one whose (wide)
    estimate is closest to the level (eq. 16). Fewer, longer steps: fewer samples off the level.
    Once any sample of the map came within ``approach_decades`` of the level the climb is off
    (:meth:`level_seen`): the approach mode and the tracking take over from there.

    With ``across_share`` > 0, where the vehicle's last ``memory`` own samples lie on a line
    (spread across it below ``across_share`` d_act) the step is d_act across that line
    (:meth:`across_line`) instead: a plane fitted to samples on a line knows only the slope along
    it, and its direction is pulled towards the line (on tuning plume 36 by 40-70 deg, so the vehicle
    climbed along the contours rather than across them).

    With ``first_here`` a vehicle with no sample of its own yet takes its first one next to where
    it stands (the nearest cells) instead of the search mode's step towards the area's centre: a
    start 3-4 decades below 1e-7 is only 1-2 decades above the map's floor (1e-12), and a blind
    first step of ~130 m down the tail's side lands on the floor, from where the search never came
    back (three of the family's tuning plumes reached no level).

    At the work area's border the slope's direction, then the heading, lose the components that
    would take the step out of the area (:func:`along_border`; the momentum only where it leads
    along the border too): the vehicle follows the border up the slope's component along it;
    where nothing is left (a corner the slope points out of on both sides) the climb stops.
    Clamping the aim into the area instead held a vehicle in the corner (0, 0) for whole flights
    on three plumes of the first family (1051, 1054, 1069): the aim landed on the corner, the
    step's small component along the border was undone by the zigzag, and no level was reached.
    """

    step_m: float = CLIMB_STEP_M
    length_m: float = CLIMB_LENGTH_M
    g_min: float = CLIMB_G_MIN
    zigzag_deg: float = CLIMB_ZIGZAG_DEG
    reach_share: float = CLIMB_REACH_SHARE
    approach_decades: float = APPROACH_DECADES
    momentum: float = CLIMB_MOMENTUM
    memory: int = CLIMB_MEMORY
    first_here: bool = True
    across_share: float = CLIMB_ACROSS_SHARE
    revisit_m: float = CLIMB_REVISIT_M

    def __post_init__(self) -> None:
        if not (isinstance(self.revisit_m, (int, float)) and math.isfinite(self.revisit_m) and self.revisit_m >= 0):
            raise InputError("climb.revisit_m", self.revisit_m, "a finite distance >= 0 m")
        if not (isinstance(self.momentum, (int, float)) and math.isfinite(self.momentum) and self.momentum >= 0):
            raise InputError("climb.momentum", self.momentum, "a finite weight >= 0")
        if not (isinstance(self.across_share, (int, float)) and 0 <= self.across_share < 1):
            raise InputError("climb.across_share", self.across_share, "a share of d_act in [0, 1)")
        if not isinstance(self.first_here, bool):
            raise InputError("climb.first_here", self.first_here, "true or false")
        if not (isinstance(self.memory, int) and self.memory >= 1):
            raise InputError("climb.memory", self.memory, "an integer number of samples >= 1")
        require_positive("climb", self, ("step_m", "length_m", "g_min", "reach_share", "approach_decades"))
        if not (isinstance(self.zigzag_deg, (int, float)) and 0 <= self.zigzag_deg < 90):
            raise InputError("climb.zigzag_deg", self.zigzag_deg, "an angle in [0, 90) degrees")

    def estimator(self, dx: float) -> LocalLinearEstimator:
        """The wide plane fit (no forgetting: the slope of a static tail does not age)."""
        return LocalLinearEstimator(dx, length_m=self.length_m, reach_m=3.0 * self.length_m)

    def level_seen(self, map: ProbabilisticMap, level_log10: float) -> bool:
        """True once a sample of the map lies within ``approach_decades`` of the level: the climb
        only brings a vehicle to its level the first time (near a source, where a wide plane fits a
        cliff poorly, climbing on would shuttle a vehicle around a small region it has found)."""
        z = map.column("z")
        return bool(z.size and np.min(np.abs(z - level_log10)) <= self.approach_decades)

    def heading(self, map: ProbabilisticMap, ux: float, uy: float) -> tuple[float, float]:
        """The unit slope direction ``(ux, uy)`` plus ``momentum`` times the unit direction of the
        vehicle's last ``memory`` own samples where that leads uphill too: on a ridge the slopes
        across it flip from step to step and cancel, the one along it adds up."""
        own = np.flatnonzero(map.column("vehicle") == map.vehicle)
        if self.momentum == 0 or own.size <= self.memory:
            return ux, uy
        xs, ys = map.column("x"), map.column("y")
        mx, my = xs[own[-1]] - xs[own[-1 - self.memory]], ys[own[-1]] - ys[own[-1 - self.memory]]
        n = math.hypot(mx, my)
        if n == 0 or mx * ux + my * uy <= 0:
            return ux, uy
        hx, hy = ux + self.momentum * mx / n, uy + self.momentum * my / n
        h = math.hypot(hx, hy)
        return hx / h, hy / h

    def select(self, map: ProbabilisticMap, estimator: LocalLinearEstimator, x: float, y: float,
               level_log10: float, params: Sampling, rng: np.random.Generator):
        """The climb's decision (a :class:`~nbtrack.sampling.two_stage.Proposal`), or None where
        the level is within reach, nothing is known or the slope is too flat."""
        if self.level_seen(map, level_log10):
            return None
        g = map.grid
        if self.first_here and not np.any(map.column("vehicle") == map.vehicle):
            return self.near(map, estimator, x, y, x, y, level_log10, params, rng)  # sample where it stands
        here = map.stats(Window.around(g, x, y, 0.0), estimator)
        mu = float(here.mean.ravel()[0])
        gx, gy = float(here.grad_x.ravel()[0]), float(here.grad_y.ravel()[0])
        slope, gap = math.hypot(gx, gy), level_log10 - mu
        if mu <= stats_prior(here, map) + PLUME_SEEN_DECADES or abs(gap) <= self.approach_decades:
            return None
        across = self.across_line(map, params.action_range)
        if across is not None:
            ok = along_border(g, x, y, *across, params.action_range)
            if ok is not None:
                return self.near(map, estimator, x, y, x + params.action_range * ok[0],
                                 y + params.action_range * ok[1], level_log10, params, rng)
        if slope < self.g_min:
            return None
        step = min(self.step_m, max(params.action_range, self.reach_share * abs(gap) / slope))
        side = 1.0 if len(map) % 2 else -1.0
        turn = math.radians(self.zigzag_deg) * side
        up = along_border(g, x, y, math.copysign(1.0, gap) * gx / slope, math.copysign(1.0, gap) * gy / slope, step)
        if up is None:
            return None
        ux, uy = along_border(g, x, y, *self.heading(map, *up), step) or up
        ax = x + step * (ux * math.cos(turn) - uy * math.sin(turn))
        ay = y + step * (ux * math.sin(turn) + uy * math.cos(turn))
        ax, ay = min(max(ax, g.xmin), g.xmax), min(max(ay, g.ymin), g.ymax)
        prop = self.near(map, estimator, x, y, ax, ay, level_log10, params, rng)
        return None if self.revisits(map, prop.x, prop.y) else prop

    def revisits(self, map: ProbabilisticMap, x: float, y: float) -> bool:
        """True where ``(x, y)`` (m) lies within ``revisit_m`` of one of the vehicle's own samples.

        Near a small region the wide fit (150 m kernel) averages over the peak, its slope can point
        back to where the vehicle came from, and the climb fell into a cycle between two spots:
        tuning plume 24 (narrow, 10^-5) sampled the same two cells 200 m from its region for 700 s
        (44 samples). Where the climb's pick comes back to its own ground, the approach mode (a
        35 m fit, never re-sampling a recent cell) takes that step instead."""
        if self.revisit_m <= 0:
            return False
        own = map.column("vehicle") == map.vehicle
        d = np.hypot(map.column("x")[own] - x, map.column("y")[own] - y)
        return bool(d.size and d.min() <= self.revisit_m)

    def across_line(self, map: ProbabilisticMap, d_act: float) -> tuple[float, float] | None:
        """The unit direction across the line of the vehicle's last ``memory`` own samples (the
        side alternating with the map's sample count) where they lie on a line (spread across it
        below ``across_share`` d_act), else None. A plane fitted to samples on a line
        knows the slope along it only, and its direction is pulled towards the line."""
        if self.across_share <= 0:
            return None
        own = np.flatnonzero(map.column("vehicle") == map.vehicle)[-self.memory:]
        if own.size < 2:
            return None
        pts = np.column_stack((map.column("x")[own], map.column("y")[own]))
        pts = pts - pts.mean(axis=0)
        _, sv, vt = np.linalg.svd(pts, full_matrices=True)
        minor = sv[1] / math.sqrt(own.size) if sv.size > 1 else 0.0
        if minor >= self.across_share * d_act or sv[0] == 0:
            return None
        side = 1.0 if len(map) % 2 else -1.0
        return side * float(vt[1, 0]), side * float(vt[1, 1])

    @staticmethod
    def near(map: ProbabilisticMap, estimator: LocalLinearEstimator, x: float, y: float, ax: float, ay: float,
             level_log10: float, params: Sampling, rng: np.random.Generator):
        """Stage 1: the ``n_c`` cells nearest the aim ``(ax, ay)`` (m), never the own cell at
        ``(x, y)``; stage 2: the one whose estimate is closest to the level (eq. 16)."""
        g = map.grid
        window = Window.around(g, ax, ay, g.dx * 1.5)
        stats = map.stats(window, estimator)
        ys, xs = g.y[window.iy0:window.iy1], g.x[window.ix0:window.ix1]
        dist = np.hypot(ys[:, None] - ay, xs[None, :] - ax).ravel()
        own = cell_index(g, x, y)
        flat_own = (own[0] - window.iy0) * window.shape[1] + (own[1] - window.ix0)
        if 0 <= own[0] - window.iy0 < window.shape[0] and 0 <= own[1] - window.ix0 < window.shape[1]:
            dist[flat_own] = np.inf  # never the own cell
        cand = np.argsort(dist, kind="stable")[: params.n_candidates]  # stage 1: nearest the aim
        pick = int(cand[random_argmin(np.abs(stats.mean.ravel()[cand] - level_log10), rng)])  # eq. 16
        iy, ix = window.iy0 + pick // window.shape[1], window.ix0 + pick % window.shape[1]
        cx, cy = g.centre_of(iy, ix)
        return Proposal(float(cx), float(cy), (int(iy), int(ix)), cand, stats)


def along_border(grid, x: float, y: float, ux: float, uy: float, step: float) -> tuple[float, float] | None:
    """The unit heading ``(ux, uy)`` without the components along which a step of ``step`` m
    from ``(x, y)`` would leave ``grid``'s area, renormalised; None where less than
    :data:`CLIMB_BORDER_SHARE` of it is left (the slope leaves the area)."""
    if not grid.xmin <= x + step * ux <= grid.xmax:
        ux = 0.0
    if not grid.ymin <= y + step * uy <= grid.ymax:
        uy = 0.0
    n = math.hypot(ux, uy)
    return (ux / n, uy / n) if n >= CLIMB_BORDER_SHARE else None


class TrackingSampler(TwoStageSampler):
    """The two-stage sampler with a search mode while the plume has not been seen (module doc).

    Parameters are those of :class:`TwoStageSampler`; ``search`` turns the search mode on;
    ``spread`` (a :class:`Spread`, or None) repels teammates on the same level once the team is
    bound (:meth:`bind`; a sampler that knows no team behaves as without it).
    """

    def __init__(self, params: Sampling, score, estimator, name: str, search: bool = True,
                 spread: Spread | None = None, climb: Climb | None = None,
                 area_search: AreaSearch = AreaSearch()):
        super().__init__(params, score, estimator, name)
        self.search = search
        self.area_search = area_search
        self._rng: np.random.Generator | None = None  # the current select's generator (search ties)
        self.spread = spread
        self.climb = climb
        self._climb_estimators: dict[float, LocalLinearEstimator] = {}
        self.team: TeamContext | None = None

    def select(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator):
        """The climb's step (:class:`Climb`) while the level is far out of reach, else both stages."""
        self._rng = rng
        if self.climb is not None:
            dx = map.grid.dx
            if dx not in self._climb_estimators:
                self._climb_estimators[dx] = self.climb.estimator(dx)
            prop = self.climb.select(map, self._climb_estimators[dx], float(position[0]), float(position[1]),
                                     math.log10(level), self.params, rng)
            if prop is not None:
                return prop
        return super().select(map, position, level, rng)

    def bind(self, team: TeamContext) -> None:
        """Take the team context (which teammates share this vehicle's level)."""
        self.team = team

    def stage1(self, map: ProbabilisticMap, stats: CellStats, level_log10: float, own: tuple[int, int]) -> np.ndarray:
        """The score's ranking (search mode: ``log K - dist(cell, area centre) / d_act``), spread:
        while tracking, away from teammates on the same level; while travelling (search or
        approach mode), away from every teammate."""
        searching = self.search and not np.any(stats.mean > stats_prior(stats, map) + PLUME_SEEN_DECADES)
        score = self._search_score(map, stats, own) if searching else super().stage1(map, stats, level_log10, own)
        if not searching and isinstance(self.score, CrossingScore):
            score = self.score.step_limit(stats, level_log10, own, score, newest_own(map))
        if self.spread is None or self.team is None or len(self.team.levels) != self.team.n_vehicles:
            return score
        approaching = getattr(self.score, "approaching", None)
        travelling = searching or (approaching is not None and approaching(stats, level_log10))
        mates = self.spread.mates(map, self.team, None if travelling else level_log10)
        if mates.size == 0:
            return score
        return score + self.spread.penalty(map, stats.window, mates).ravel()

    def _search_score(self, map: ProbabilisticMap, stats: CellStats, own: tuple[int, int]) -> np.ndarray:
        """``log K - dist(cell, target) / d_act`` (flat), the target that of :attr:`area_search`
        (:class:`~nbtrack.sampling.search.AreaSearch`: the area's centre first)."""
        g, w = map.grid, stats.window
        x, y = g.centre_of(*own)
        team = self.team is not None and self.team.n_vehicles > 1
        mates = Spread().mates(map, self.team, None) if team else np.zeros((0, 2))
        d_com = self.team.control.d_com if team else math.inf
        cx, cy = self.area_search.target(map, float(x), float(y), mates, d_com, self._rng)
        ys, xs = g.y[w.iy0:w.iy1], g.x[w.ix0:w.ix1]
        dist = np.hypot(ys[:, None] - cy, xs[None, :] - cx)
        score = np.log(kalman_gain(stats.precision, map.sigma2)) - dist / self.params.action_range
        return score.ravel()


def newest_own(map: ProbabilisticMap) -> float | None:
    """The log10 value of the map owner's newest own sample, or None where it has none."""
    own = np.flatnonzero(map.column("vehicle") == map.vehicle)
    return float(map.column("z")[own[-1]]) if own.size else None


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
               approach_decades: float = APPROACH_DECADES, cell_resolution: bool = True,
               climb: Climb | None = None, area_search: AreaSearch = AreaSearch(),
               approach_m: float = math.inf, step_bands: float = math.inf,
               step_min_slope: float = 0.0) -> Sampler:
    """``track``: crossing score on local-linear estimates with forgetting ``tau_s``, search mode,
    same-level teammates spread (``spread=None``: not), approach mode beyond ``approach_decades``
    (``inf``: never) or where every cell's crossing is estimated beyond ``approach_m`` m
    (``inf``: never; :meth:`CrossingScore.approaching`), tracking steps no longer than ``step_bands``
    on-level bands of the own cell's slope (``inf``: d_act) where that slope is at least
    ``step_min_slope`` (log10 units per m; :meth:`CrossingScore.step_limit`), the climb of :class:`Climb` (``None``: not), the search's target from
    ``area_search`` (``AreaSearch(cover=False)``: the area's centre only, as before issue 20)."""
    score = CrossingScore(params.noise_variance, width_m, recency=recency, approach_decades=approach_decades,
                          cell_resolution=cell_resolution, approach_m=approach_m, step_bands=step_bands,
                          step_min_slope=step_min_slope)
    estimator = _estimator(tau_s, value_band=DEFAULT_VALUE_BAND if recency else math.inf)
    return TrackingSampler(params, score, estimator, name, spread=spread, climb=climb, area_search=area_search)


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
#: - ``track-nospread``: ``track`` without the repulsion (what sharing alone does);
#: - ``track-climb``: ``track`` with the climb of :class:`Climb` while the level is far out of reach
#:   (issue 20's plume family; not the default: docs/tracking.md, "The plume family").
for _name, _factory in {
    "linear": make_linear,
    "linear-straddle": make_linear_straddle,
    "track-noage": lambda p: make_track(p, math.inf, recency=False, name="track-noage"),
    "track-gain": lambda p: make_track(p, recency=False, name="track-gain"),
    "track": make_track,
    "track-nospread": lambda p: make_track(p, name="track-nospread", spread=None),
    "track-noapproach": lambda p: make_track(p, name="track-noapproach", approach_decades=math.inf),
    "track-climb": lambda p: make_track(p, name="track-climb", climb=Climb(), approach_m=CLIMB_APPROACH_M,
                                         step_bands=CLIMB_STEP_BANDS, step_min_slope=CLIMB_STEP_MIN_SLOPE),
}.items():
    register(_name, _factory)
