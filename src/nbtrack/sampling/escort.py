"""Escort: inner-level vehicles follow an outer-level teammate so the team can reach a long contour.

The MPC keeps every pair within d_com (3000 m in the paper). A low level (an outer contour) can
be much longer than the team's spread allows while the other vehicles stay on their own, inner
contours near the source: on the embedded plume the 1e-7 contour reaches ~10 km downwind, the
1e-5 contour lies within 1 km of the source. :class:`Escort` wraps a sampler. While

- a teammate assigned a *lower* level (a longer, enclosing contour) is, as far as this vehicle
  knows, at least ``stretch * d_com`` away, and
- this vehicle's own level is already well sampled (at least ``min_on_level`` of the map's
  samples lie within 10^0.25 of it),

it steps ``d_act`` towards that teammate instead of refining its own contour, so the MPC lets the
outer vehicle go on; otherwise it is the wrapped sampler. Where a teammate is comes from the
shared map only: the position of its newest sample (what this vehicle can know; sampling points
are seconds apart, so this lags by about 100 m).

Escorting vehicles all head for the same teammate, so with a :class:`~nbtrack.sampling.track.Spread`
the step is instead the cell of the action area that maximises
``-PULL |c - mate| / d_act`` plus the spread penalty of *every* other teammate (an escort is
travel, not tracking: a teammate of any level nearby is one to keep away from). Without
teammates nearby that is the straight step; with them the escorts fan out instead of converging
on one line at the collision margin.

**Outer reach** (``sampling.outer_reach``, maps in the plume frame only; docs/dynamic.md): an
outer contour longer than the team's laps is mapped only as far downwind as its vehicle went, and
the map ends at the hull of its samples. A vehicle on the team's lowest (outermost) level whose
own level is well sampled (as above) looks along the plume's axis (from the frame's source in the
direction the newest sample's wind blows to) at the map's samples within :data:`REACH_BAND_M` of
the axis: where the farthest of them is still at or above its level (on-level band included: the
region is open there) and lies more than :data:`REACH_MARGIN_M` short of the work area's border
along the axis, it steps ``d_act`` towards the axis point ``2 d_act`` beyond that sample instead
of tracking; once the far end is sampled (a sample there below the level, or the border reached)
the tracker takes over.
"""

from __future__ import annotations

import math

import numpy as np

from ..config import Sampling
from ..errors import InputError
from ..levels import ON_LEVEL_DECADES
from ..mapping import ProbabilisticMap, Window
from ..mapping.estimate import memory_s
from ..mapping.frame import DIRECTION_STEP_DEG
from .base import Sampler, TeamContext, bind_team, random_argmin, register
from .track import Spread, make_track

#: Escort once an outer teammate is this share of d_com away.
DEFAULT_STRETCH = 0.85
#: Own level counts as well sampled after this many on-level samples in the map.
DEFAULT_MIN_ON_LEVEL = 300
#: Weight of the distance to the escorted teammate, per d_act, against the spread penalty (the
#: search mode's pull towards the area centre has the same form).
ESCORT_PULL = 2.0
#: Outer reach: the half-width of the band about the plume's axis whose farthest sample says whether
#: the region is open downwind, m.
REACH_BAND_M = 300.0
#: Outer reach: no reach once the farthest sample is this close to the border along the axis, m.
REACH_MARGIN_M = 500.0


class Escort:
    """A sampler that escorts outer-level teammates when the team is stretched (see module doc)."""

    def __init__(self, inner: Sampler, params: Sampling, stretch: float = DEFAULT_STRETCH,
                 min_on_level: int = DEFAULT_MIN_ON_LEVEL, name: str = "track-escort",
                 spread: Spread | None = None):
        if not 0 < stretch <= 1:
            raise InputError("stretch", stretch, "a share of d_com in (0, 1]")
        self.inner, self.params, self.name, self.spread = inner, params, name, spread
        self.stretch, self.min_on_level = float(stretch), int(min_on_level)
        self.team: TeamContext | None = None
        self.escorting = 0  #: proposals made in escort mode (for diagnostics)
        self.reaching = 0  #: proposals made in outer-reach mode (for diagnostics)

    def bind(self, team: TeamContext) -> None:
        """Take the team context (index, levels, d_com); passed on to the wrapped sampler."""
        self.team = team
        bind_team(self.inner, team)

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        goal = self._escort_goal(map, np.asarray(position, dtype=float), level, rng)
        if goal is not None:
            self.escorting += 1
            return goal
        goal = self._reach_goal(map, np.asarray(position, dtype=float), level)
        if goal is not None:
            self.reaching += 1
            return goal
        return self.inner.propose(map, position, level, rng)

    # --- the rule -------------------------------------------------------------------------------
    def _escort_goal(self, map: ProbabilisticMap, position: np.ndarray, level: float,
                     rng: np.random.Generator) -> tuple[float, float] | None:
        team = self.team
        if team is None or len(team.levels) != team.n_vehicles or len(map) == 0:
            return None
        mate = self._farthest_outer_mate(map, position, level)
        if mate is None or np.hypot(*(mate - position)) < self.stretch * team.control.d_com:
            return None
        if self._on_level_count(map, level) < self.min_on_level:
            return None
        others = self.spread.mates(map, team, None) if self.spread is not None else np.zeros((0, 2))
        if others.size:
            return self._spread_step(map, position, mate, others, rng)
        step = (mate - position) / np.hypot(*(mate - position)) * self.params.action_range
        g = team.grid
        x = float(np.clip(position[0] + step[0], g.xmin + g.dx / 2, g.xmax - g.dx / 2))
        y = float(np.clip(position[1] + step[1], g.ymin + g.dx / 2, g.ymax - g.dx / 2))
        iy, ix = g.cell_of(x, y)
        cx, cy = g.centre_of(iy, ix)
        return float(cx), float(cy)

    def _reach_goal(self, map: ProbabilisticMap, position: np.ndarray, level: float) -> tuple[float, float] | None:
        """The outer reach's step (module doc), or None where it does not apply."""
        team = self.team
        if (not getattr(self.params, "outer_reach", False) or map.frame is None or team is None
                or not team.levels or level > min(team.levels) or len(map) == 0
                or self._on_level_count(map, level) < self.min_on_level):
            return None
        p = map.projected()
        a = math.radians(270.0 - p.ref[0] * DIRECTION_STEP_DEG)  # the plume's axis, from +x
        ex, ey = math.cos(a), math.sin(a)
        sx, sy = map.frame.source
        dx, dy = p.x - sx, p.y - sy
        r, n = dx * ex + dy * ey, dy * ex - dx * ey
        band = np.flatnonzero(p.inside & (np.abs(n) <= REACH_BAND_M) & (r > 0))
        if not band.size:
            return None
        far = band[np.argmax(r[band])]
        if p.z[far] < math.log10(level) - ON_LEVEL_DECADES:
            return None  # the region closes within the samples: its far end is mapped
        g = team.grid
        if r[far] >= border_distance(g, sx, sy, ex, ey) - REACH_MARGIN_M:
            return None
        d_act = self.params.action_range
        aim = np.array([sx, sy]) + (r[far] + 2.0 * d_act) * np.array([ex, ey])
        step = aim - position
        dist = float(np.hypot(*step))
        if dist == 0:
            return None
        x, y = position + step / dist * min(d_act, dist)
        x = float(np.clip(x, g.xmin + g.dx / 2, g.xmax - g.dx / 2))
        y = float(np.clip(y, g.ymin + g.dx / 2, g.ymax - g.dx / 2))
        return tuple(float(c) for c in g.centre_of(*g.cell_of(x, y)))

    def _spread_step(self, map: ProbabilisticMap, position: np.ndarray, mate: np.ndarray,
                     others: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
        """The action-area cell best for ``-PULL |c - mate| / d_act`` + the spread penalty of ``others``."""
        g, d_act = map.grid, self.params.action_range
        w = Window.around(g, float(position[0]), float(position[1]), d_act)
        ys, xs = g.y[w.iy0:w.iy1], g.x[w.ix0:w.ix1]
        score = -ESCORT_PULL * np.hypot(ys[:, None] - mate[1], xs[None, :] - mate[0]) / d_act
        score = (score + self.spread.penalty(map, w, others)).ravel()
        k = random_argmin(-score, rng)
        return float(xs[k % xs.size]), float(ys[k // xs.size])

    def _farthest_outer_mate(self, map: ProbabilisticMap, position: np.ndarray, level: float) -> np.ndarray | None:
        """Newest known position of the farthest teammate assigned a lower level, m (or None)."""
        team = self.team
        best, best_d = None, -math.inf
        for v, lv in enumerate(team.levels):
            seen = map.last_seen(v) if v != team.vehicle and lv < level else None
            if seen is None:
                continue
            p = np.array(seen[1:])
            d = float(np.hypot(*(p - position)))
            if d > best_d:
                best, best_d = p, d
        return best

    def _on_level_count(self, map: ProbabilisticMap, level: float) -> int:
        """Samples in the map within ``ON_LEVEL_DECADES`` of ``level`` (any vehicle's) that the map
        still counts: with process noise, those younger than its memory (docs/dynamic.md), so a
        vehicle whose own level has been forgotten stops escorting and goes back to it."""
        z = map.column("z")
        if map.process_noise > 0:
            z = z[map.now - map.column("t") <= memory_s(map.sigma2, map.process_noise)]
        return int(np.count_nonzero(np.abs(z - math.log10(level)) <= ON_LEVEL_DECADES))


def border_distance(grid, x: float, y: float, ux: float, uy: float) -> float:
    """How far (m) from ``(x, y)`` inside ``grid`` along the unit direction ``(ux, uy)`` the work area's border is."""
    out = math.inf
    for u, p, lo, hi in ((ux, x, grid.xmin, grid.xmax), (uy, y, grid.ymin, grid.ymax)):
        if u != 0:
            out = min(out, ((hi if u > 0 else lo) - p) / u)
    return out


def make_track_escort(params: Sampling, spread: bool = True, name: str = "track-escort") -> Sampler:
    """``track-escort``: the ``track`` sampler with the escort rule (``spread=False``: without
    the repulsion of same-level teammates, ``track-nospread`` inside)."""
    sp = Spread() if spread else None
    return Escort(make_track(params, spread=sp), params, name=name, spread=sp)


register("track-escort", make_track_escort)
register("track-escort-nospread", lambda p: make_track_escort(p, spread=False, name="track-escort-nospread"))
