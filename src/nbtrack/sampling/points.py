"""Sampling-point bookkeeping and the simulated sensor (paper III-B/C, SPEC decision 4).

One :class:`SamplingPoints` per vehicle, shared by the simulation loop and the sampler harness:

- a point is *reached* while the vehicle is inside the point's grid cell;
- it is *processed* once the vehicle has stayed there ``n_m`` s without leaving (the sample is
  taken at that step);
- it *expires* ``t_life`` s after its creation if not processed by then, and must be replaced.

Per step the caller does::

    event = points.update(x, y, t)            # PROCESSED -> measure, map.record(...)
    if points.point is None:                  # nothing assigned, processed or expired
        points.assign(*sampler.propose(map, (x, y), level, rng), t)
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..grid import Grid

#: Slack for comparing times given as floats, s.
_T_EPS = 1e-9


class PointStatus(enum.Enum):
    """What :meth:`SamplingPoints.update` found."""

    NONE = "none"  #: no point assigned
    PENDING = "pending"  #: assigned, not yet processed (the vehicle may be inside the cell)
    PROCESSED = "processed"  #: dwelt long enough: take the sample now
    EXPIRED = "expired"  #: lifetime over, not processed: replace it


@dataclass(frozen=True)
class SamplingPoint:
    """A sampling point: cell centre ``(x, y)`` m, its cell ``(iy, ix)``, creation time ``created`` s."""

    x: float
    y: float
    iy: int
    ix: int
    created: float


@dataclass(frozen=True)
class PointEvent:
    """Result of one update: the status and the point it concerns (``None`` for ``NONE``)."""

    status: PointStatus
    point: SamplingPoint | None


class SamplingPoints:
    """One vehicle's current sampling point, its dwell and lifetime (SPEC decision 4).

    Parameters
    ----------
    grid:
        The work area; "reached" means inside the point's cell of this grid.
    t_life:
        Lifetime from creation, s (paper 25 s).
    n_m:
        Dwell needed to process, s (paper 1 s): processed at the first step ``t`` with the vehicle
        inside the cell at every step since ``t - n_m``.
    """

    def __init__(self, grid: Grid, t_life: float = 25.0, n_m: float = 1.0):
        if not (math.isfinite(t_life) and t_life > 0):
            raise InputError("t_life", t_life, "a finite lifetime > 0 s")
        if not (math.isfinite(n_m) and n_m >= 0):
            raise InputError("n_m", n_m, "a finite dwell time >= 0 s")
        self.grid = grid
        self.t_life = float(t_life)
        self.n_m = float(n_m)
        self.point: SamplingPoint | None = None
        self._arrived: float | None = None

    def assign(self, x: float, y: float, t: float) -> SamplingPoint:
        """Make the cell holding ``(x, y)`` the current point, created at ``t`` s (replaces any)."""
        if not bool(self.grid.contains(x, y)):
            raise InputError("sampling point", (x, y), f"a point inside the work area {self.grid.extent}")
        iy, ix = self.grid.cell_of(x, y)
        cx, cy = self.grid.centre_of(iy, ix)
        self.point = SamplingPoint(float(cx), float(cy), int(iy), int(ix), float(t))
        self._arrived = None
        return self.point

    def state_dict(self) -> dict:
        """The bookkeeping as plain values (checkpoints): the point's fields or None, the arrival time, s."""
        p = self.point
        point = None if p is None else [p.x, p.y, p.iy, p.ix, p.created]
        return {"point": point, "arrived": self._arrived}

    def load_state(self, state: dict) -> None:
        """Restore what :meth:`state_dict` returned."""
        p = state["point"]
        self.point = None if p is None else SamplingPoint(float(p[0]), float(p[1]), int(p[2]), int(p[3]), float(p[4]))
        self._arrived = None if state["arrived"] is None else float(state["arrived"])

    def inside(self, x: float, y: float) -> bool:
        """True if ``(x, y)`` m lies in the current point's cell."""
        p = self.point
        if p is None:
            return False
        g = self.grid
        return (math.floor((x - g.xmin) / g.dx) == p.ix) and (math.floor((y - g.ymin) / g.dx) == p.iy)

    def update(self, x: float, y: float, t: float) -> PointEvent:
        """Advance the bookkeeping to time ``t`` s with the vehicle at ``(x, y)`` m.

        A processed or expired point is cleared (``self.point`` becomes ``None``); processing wins
        over expiry at the same step.
        """
        p = self.point
        if p is None:
            return PointEvent(PointStatus.NONE, None)
        if self.inside(x, y):
            if self._arrived is None:
                self._arrived = t
            if t - self._arrived >= self.n_m - _T_EPS:
                self.point = None
                return PointEvent(PointStatus.PROCESSED, p)
        else:
            self._arrived = None
        if t - p.created >= self.t_life - _T_EPS:
            self.point = None
            return PointEvent(PointStatus.EXPIRED, p)
        return PointEvent(PointStatus.PENDING, p)


def measure(field, x: float, y: float, sigma2: float, floor: float, rng: np.random.Generator) -> float:
    """A noisy log10 measurement at ``(x, y)`` m (III-B, SPEC decision 1).

    ``log10(max(c, floor)) + N(0, sigma2)`` with ``c = field.at(x, y)`` in kg m-3 (at a cell centre
    that is the cell's value) and ``sigma2`` in (log10 units)^2, noise from ``rng``.
    """
    c = float(np.asarray(field.at(x, y), dtype=float).reshape(-1)[0])
    return math.log10(max(c, floor)) + float(rng.normal(0.0, math.sqrt(sigma2)))
