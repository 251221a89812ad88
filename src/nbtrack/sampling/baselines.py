"""Baseline sampling strategies behind the :class:`~nbtrack.sampling.base.Sampler` interface.

- ``straddle``: the level-set acquisition of Bryan et al. (2005), ``1.96 sigma - |mu - l|``,
  maximised over the action area on the same cell statistics as the paper's sampler (a
  :class:`~nbtrack.sampling.two_stage.TwoStageSampler` with this stage-1 score and one candidate).
- ``lawnmower``: a coordinated boustrophedon sweep of the whole work area by the team; the team's
  lanes lie side by side, so vehicles flying them in step stay within ``d_com`` of each other.
- ``follower``: a classic bang-bang boundary follower; it turns by a fixed angle toward the level
  by the sign of its last measurement minus the level, after flying straight until it first
  measures at or above the level.

All three are stateless between calls: what they need is read from the map (the vehicle's own
samples), so a checkpointed map restores them exactly.

The lawnmower needs to know its place in the team: it takes a
:class:`~nbtrack.sampling.base.TeamContext` through ``bind`` (:func:`~nbtrack.sampling.base.bind_team`);
an unbound lawnmower sweeps as a team of one (lane spacing ``2 d_imp``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..grid import Grid
from ..mapping import CellStats, ProbabilisticMap
from ..mapping.estimate import cell_index
from ..config import Sampling
from ..levels import level_log10
from .base import Sampler, TeamContext, impact_estimator, register
from .two_stage import TwoStageSampler

#: Bryan et al.'s straddle weight of the standard deviation (the 95 % two-sided quantile).
STRADDLE_BETA = 1.96

#: Share of d_com that the lanes of one strip may span (a margin for the vehicles being out of step).
LANE_DCOM_SHARE = 0.9


# --- straddle ----------------------------------------------------------------------------
def straddle_score(stats: CellStats, level_log10: float, own_cell: tuple[int, int]) -> np.ndarray:
    """Bryan et al.'s straddle ``1.96 sigma - |mu - l|`` per cell, log10 units (unknown cells: inf)."""
    return STRADDLE_BETA * np.sqrt(stats.var) - np.abs(stats.mean - level_log10)


def make_straddle(params: Sampling, name: str = "straddle") -> TwoStageSampler:
    """The straddle sampler: best straddle score of the action area, on the paper sampler's estimates."""
    return TwoStageSampler(params.model_copy(update={"n_candidates": 1}), straddle_score,
                           lambda dx: impact_estimator(params, dx), name)


# --- helpers on the vehicle's own samples --------------------------------------------------
def own_samples(map: ProbabilisticMap) -> tuple[np.ndarray, np.ndarray]:
    """The map owner's own samples in the order taken: positions (k, 2) m and log10 values (k,)."""
    mine = np.flatnonzero(map.column("vehicle") == map.vehicle)
    order = mine[np.argsort(map.column("t")[mine], kind="stable")]
    xy = np.column_stack([map.column("x")[order], map.column("y")[order]])
    return xy, map.column("z")[order]


def _cell_centre(grid: Grid, x: float, y: float) -> tuple[float, float]:
    """Centre of the grid cell holding ``(x, y)`` (clipped to the grid), m."""
    cx, cy = grid.centre_of(*cell_index(grid, x, y))
    return (float(cx), float(cy))


# --- lawnmower ------------------------------------------------------------------------------
def leg_time(length: float, v_max: float, a_max: float, dwell: float) -> float:
    """Time to fly ``length`` m from rest to rest (bang-bang, speed-limited) and dwell ``dwell`` s, s."""
    if length * a_max <= v_max**2:
        travel = 2.0 * math.sqrt(length / a_max)
    else:
        travel = length / v_max + v_max / a_max
    return travel + dwell + 1.0  # one step to settle inside the cell


def lane_spacing(team: TeamContext, along: float, dwell: float, fallback: float) -> float:
    """Lane spacing, m: about the narrowest that still lets the team sweep the area once in ``team.duration``.

    A vehicle's path length is estimated from stop-and-go legs of ``along`` m (:func:`leg_time`):
    ``L = speed * duration``. Its path is ``H / (n s)`` lanes of width ``W`` plus joins adding up
    to about ``H``, so ``s = W H / (n (L - H))``. The spacing is capped so a strip's lanes span at
    most ``LANE_DCOM_SHARE * d_com`` (also when the team cannot even fly ``H``) and is at least
    ``along``. With an unknown duration it is ``fallback``.
    """
    n, g = team.n_vehicles, team.grid
    width, height = g.xmax - g.xmin, g.ymax - g.ymin
    reach = team.duration * along / leg_time(along, team.control.v_max, team.control.a_max, dwell)
    if not math.isfinite(team.duration):
        s = fallback
    elif reach > height:
        s = width * height / (n * (reach - height))
    else:
        s = math.inf
    if n > 1:
        s = min(s, LANE_DCOM_SHARE * team.control.d_com / (n - 1))
    return max(min(s, height), along)


def sweep_path(team: TeamContext, spacing: float, along: float) -> np.ndarray:
    """One vehicle's waypoints (k, 2) m of the team's boustrophedon sweep.

    The area is cut into strips of ``n`` lanes parallel to x (the lane spacing shrunk so whole
    strips fill the height); vehicle ``i`` flies lane ``i`` of each strip, the strips alternate in
    direction, and a leg parallel to y joins lane ``i`` of one strip to lane ``i`` of the next.
    Waypoints are at most ``along`` m apart on lanes and joins alike.
    """
    g, n, i = team.grid, team.n_vehicles, team.vehicle
    width, height = g.xmax - g.xmin, g.ymax - g.ymin
    strips = max(1, math.ceil(height / (n * spacing)))
    s = height / (strips * n)
    margin = min(s, width) / 2
    xs = np.linspace(g.xmin + margin, g.xmax - margin, max(2, math.ceil((width - 2 * margin) / along) + 1))
    parts = []
    for j in range(strips):
        y = g.ymin + (j * n + i + 0.5) * s
        parts.append(np.column_stack([xs if j % 2 == 0 else xs[::-1], np.full(xs.size, y)]))
        if j + 1 < strips:
            ys = np.linspace(y, y + n * s, max(2, math.ceil(n * s / along) + 1))[1:-1]
            parts.append(np.column_stack([np.full(ys.size, parts[-1][-1, 0]), ys]))
    return np.concatenate(parts)


def ping_pong(k: int, size: int) -> int:
    """Index of the ``k``-th visit of a path of ``size`` points flown forth, back, forth, ..."""
    if size < 2:
        return 0
    period = 2 * (size - 1)
    r = k % period
    return r if r < size else period - r


class LawnmowerSampler:
    """A coordinated boustrophedon sweep of the work area (see :func:`sweep_path`).

    The next point is the waypoint after the vehicle's own samples so far: a point that expired
    is proposed again, a processed one is followed by the next. After the sweep the path is flown
    back. The level is ignored.

    Parameters
    ----------
    params:
        ``d_act`` is the default waypoint spacing along the path, ``d_imp`` (twice) the lane
        spacing when the mission length is unknown, ``n_m`` the dwell per waypoint.
    team:
        The vehicle's place in the team (:meth:`bind` sets it later).
    along, spacing:
        Waypoint and lane spacing, m (default: ``d_act`` and :func:`lane_spacing`).
    """

    def __init__(self, params: Sampling = Sampling(), team: TeamContext | None = None,
                 along: float | None = None, spacing: float | None = None, name: str = "lawnmower"):
        self.params = params
        self.along = float(along) if along is not None else params.action_range
        self.spacing = spacing
        self.name = name
        self.team = team
        self._path: np.ndarray | None = None
        for label, value in (("lawnmower.along", self.along), ("lawnmower.spacing", spacing)):
            if value is not None and not (math.isfinite(value) and value > 0):
                raise InputError(label, value, "a finite spacing > 0 m")

    def bind(self, team: TeamContext) -> None:
        """Set the team context (vehicle index, team size, area, duration, limits)."""
        self.team = team
        self._path = None

    def path(self, map: ProbabilisticMap) -> np.ndarray:
        """This vehicle's waypoints (k, 2) m, built once."""
        if self._path is None:
            team = self.team or TeamContext(0, 1, map.grid)
            s = self.spacing or lane_spacing(team, self.along, self.params.dwell, 2 * self.params.impact_range)
            self._path = sweep_path(team, s, self.along)
        return self._path

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """The next waypoint not yet sampled (cell centre, m)."""
        path = self.path(map)
        k = int(np.count_nonzero(map.column("vehicle") == map.vehicle))
        x, y = path[ping_pong(k, len(path))]
        return _cell_centre(map.grid, x, y)


# --- boundary follower ------------------------------------------------------------------------
class BoundaryFollower:
    """Classic bang-bang boundary following on the vehicle's own measurements.

    Heading = direction from its second-last to its last sample (at first: toward the area's
    centre). Until one of its samples reaches the level it flies straight (search); afterwards it
    turns by ``turn`` to the left when the last measurement is below the level and to the right
    when above, so it circles the super-level set counter-clockwise. Steps are ``step`` m.

    Parameters
    ----------
    params:
        ``d_act`` is the default step (so every point lies in the action area).
    step:
        Distance between sampling points, m.
    turn:
        Turn per step, degrees.
    """

    def __init__(self, params: Sampling = Sampling(), step: float | None = None,
                 turn: float = 30.0, name: str = "follower"):
        self.params = params
        self.step = float(step) if step is not None else params.action_range
        self.turn = math.radians(turn)
        self.name = name
        if not (math.isfinite(self.step) and self.step > 0):
            raise InputError("follower.step", step, "a finite step > 0 m")
        if not (math.isfinite(turn) and 0 < turn < 180):
            raise InputError("follower.turn", turn, "an angle in (0, 180) degrees")

    def propose(self, map: ProbabilisticMap, position, level: float, rng: np.random.Generator) -> tuple[float, float]:
        """Next sampling point (cell centre, m), ``step`` m from the last sample."""
        lvl = level_log10(level)
        g = map.grid
        xy, z = own_samples(map)
        here = xy[-1] if len(z) else np.asarray(position, dtype=float)[:2]
        heading = self._heading(g, xy, here)
        if len(z) and bool(np.any(z >= lvl)):
            heading += self.turn if z[-1] < lvl else -self.turn
        for extra in np.radians([0.0, 90.0, 180.0, 270.0]):  # turn away from the border
            x, y = here + self.step * np.array([math.cos(heading + extra), math.sin(heading + extra)])
            if bool(g.contains(x, y)):
                return _cell_centre(g, x, y)
        return _cell_centre(g, *here)

    @staticmethod
    def _heading(grid: Grid, xy: np.ndarray, here: np.ndarray) -> float:
        """Direction of the last move, rad; toward the area's centre when there is none."""
        if len(xy) >= 2 and np.any(xy[-1] != xy[-2]):
            d = xy[-1] - xy[-2]
        else:
            d = np.array([(grid.xmin + grid.xmax) / 2, (grid.ymin + grid.ymax) / 2]) - here
        return math.atan2(d[1], d[0]) if np.any(d != 0) else 0.0


def make_lawnmower(params: Sampling) -> LawnmowerSampler:
    """Registry factory: a lawnmower with default spacings, unbound (see :func:`bind_team`)."""
    return LawnmowerSampler(params)


def make_follower(params: Sampling) -> BoundaryFollower:
    """Registry factory: a boundary follower with step ``d_act`` and 30 degree turns."""
    return BoundaryFollower(params)


register("straddle", make_straddle)
register("lawnmower", make_lawnmower)
register("follower", make_follower)
