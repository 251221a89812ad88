"""Where a vehicle that has seen nothing of the plume heads: the area search (issue 20).

The search mode of :class:`~nbtrack.sampling.track.TrackingSampler` (while no estimate of the
action area is above the floor) ranks the action area's cells by ``log K - |c - target| / d_act``:
the cell towards the *target*, never over the same ground. :class:`AreaSearch` picks the target
from the shared map, in three phases:

1. **the area's centre**, until a sample of the team lies within ``centre_m`` of it (the search
   as it was: on the paper's plume the team meets the plume on the way, so its default mission is
   unchanged);
2. **the team's sighting**: once any sample of the shared map is above the floor (by
   ``seen_decades``), the nearest such sample -- a vehicle goes where a teammate saw the plume;
3. **the unvisited area**: otherwise the work area is split into square search cells of
   ``cell_m``; a cell is visited once any sample of the team lies in it. The target is the
   nearest unvisited cell's centre among those this vehicle is nearer to than any teammate is
   (the team's newest samples: the vehicles share the ground out rather than search it twice),
   and only cells within ``team_share * d_com`` of every teammate's newest sample, so the target
   never asks the MPC to break the team's connectivity (eq. 5). Without such a cell: the unvisited
   cell nearest the team's centroid (the whole team moves on together). Nearest-unvisited from
   the centre grows the searched ground outwards, ring by ring.

Without phase 3 a team whose plume is away from the centre (and exactly 0 there) circles the
centre for the whole mission: plumes 1102, 1112 and 1114 of the family (docs/tracking.md,
"The plume family"). Ties between equally near cells are broken with the caller's seeded
generator (SPEC decision 3). Everything is a function of the shared map, so a run stays a function
of config and seed (and of its checkpoints).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..mapping import ProbabilisticMap
from .base import random_argmin, require_positive

#: Side of the search cells, m (~10 d_act: a 10 km area in 100 cells; the family's plumes are seen,
#: 0.5 decade above the floor, over 9-38 km^2 of it).
SEARCH_CELL_M = 1000.0
#: The centre counts as reached once a sample of the team lies this close to it, m.
SEARCH_CENTRE_M = 300.0
#: Targets lie within this share of d_com of every teammate's newest sample.
SEARCH_TEAM_SHARE = 0.6
#: A sample sees the plume this far above the map's floor, log10 units (the search mode's test).
SEARCH_SEEN_DECADES = 0.5


@dataclass(frozen=True)
class AreaSearch:
    """The search's target (module doc): centre, then the team's sighting, then unvisited ground.

    ``cell_m`` (m) is the search cell's side, ``centre_m`` (m) when the centre counts as reached,
    ``team_share`` the share of d_com within which targets keep to every teammate, ``cover``
    False keeps the centre as the only target (the search as it was).
    """

    cell_m: float = SEARCH_CELL_M
    centre_m: float = SEARCH_CENTRE_M
    team_share: float = SEARCH_TEAM_SHARE
    seen_decades: float = SEARCH_SEEN_DECADES
    cover: bool = True

    def __post_init__(self) -> None:
        require_positive("search", self, ("cell_m", "centre_m", "seen_decades"))
        if not (isinstance(self.team_share, (int, float)) and 0 < self.team_share <= 1):
            raise InputError("search.team_share", self.team_share, "a share of d_com in (0, 1]")
        if not isinstance(self.cover, bool):
            raise InputError("search.cover", self.cover, "true or false")

    def target(self, map: ProbabilisticMap, x: float, y: float, mates: np.ndarray, d_com: float,
               rng: np.random.Generator) -> tuple[float, float]:
        """The target (x, y), m, of the vehicle at ``(x, y)`` (m) whose teammates' newest samples
        are ``mates`` ((k, 2), m; d_com in m, ``inf``: no team)."""
        g = map.grid
        centre = ((g.xmin + g.xmax) / 2, (g.ymin + g.ymax) / 2)
        xs, ys = map.column("x"), map.column("y")
        if not self.cover or not np.any(np.hypot(xs - centre[0], ys - centre[1]) <= self.centre_m):
            return centre  # phase 1
        seen = np.flatnonzero(map.column("z") > map.prior_mean + self.seen_decades)
        if seen.size:  # phase 2
            k = seen[random_argmin(np.hypot(xs[seen] - x, ys[seen] - y), rng)]
            return float(xs[k]), float(ys[k])
        cx, cy = self.unvisited(map)  # phase 3
        if cx.size == 0:
            return centre
        d_own = np.hypot(cx - x, cy - y)
        if mates.size:
            d_mates = np.hypot(cx[:, None] - mates[None, :, 0], cy[:, None] - mates[None, :, 1])
            near = np.all(d_mates <= self.team_share * d_com, axis=1)
            mine = near & (d_own <= d_mates.min(axis=1))
            ok = mine if mine.any() else near
            if not ok.any():  # no unvisited cell within reach of the team: move on together
                team = np.vstack([mates, [[x, y]]]).mean(axis=0)
                k = random_argmin(np.hypot(cx - team[0], cy - team[1]), rng)
                return float(cx[k]), float(cy[k])
            d_own = np.where(ok, d_own, np.inf)
        k = random_argmin(d_own, rng)
        return float(cx[k]), float(cy[k])

    def unvisited(self, map: ProbabilisticMap) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x, y), m, of the search cells with no sample of the map in them."""
        g = map.grid
        nx = max(1, int(round((g.xmax - g.xmin) / self.cell_m)))
        ny = max(1, int(round((g.ymax - g.ymin) / self.cell_m)))
        ex, ey = np.linspace(g.xmin, g.xmax, nx + 1), np.linspace(g.ymin, g.ymax, ny + 1)
        counts, _, _ = np.histogram2d(map.column("x"), map.column("y"), bins=(ex, ey))
        ix, iy = np.nonzero(counts == 0)
        return (ex[ix] + ex[ix + 1]) / 2, (ey[iy] + ey[iy + 1]) / 2
