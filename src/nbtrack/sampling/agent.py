"""One vehicle's sampling side per time step, shared by the simulation loop and the harness.

Per step (SPEC "The system in one picture") the loop calls, for every vehicle::

    event = agent.observe(field, x, y, t)     # measure + record if the point was processed
    exchange.share(positions)                 # nbtrack.mapping.Exchange over all agents' maps
    point = agent.target(x, y, t)             # the point to steer to (a new one if needed)
"""

from __future__ import annotations

import numpy as np

from ..mapping import ProbabilisticMap
from .params import SamplingParams
from .points import PointEvent, PointStatus, SamplingPoint, SamplingPoints, measure
from .sampler import Proposal, Sampler


class SamplingAgent:
    """A vehicle's map, sampler, assigned level, sampling point and RNG.

    Parameters
    ----------
    map:
        The vehicle's own map (e.g. ``params.new_map(grid, vehicle)``).
    sampler:
        Its strategy (``make_sampler(name, params)``).
    level:
        Assigned concentration level, kg m-3.
    params:
        For ``t_life``, ``n_m``, ``sigma2``, ``floor``.
    rng:
        The vehicle's seeded generator (sampler ties and measurement noise).
    """

    def __init__(self, map: ProbabilisticMap, sampler: Sampler, level: float, params: SamplingParams,
                 rng: np.random.Generator):
        self.map = map
        self.sampler = sampler
        self.level = float(level)
        self.params = params
        self.rng = rng
        self.points = SamplingPoints(map.grid, params.t_life, params.n_m)
        self.proposals = 0
        #: The last two-stage decision (``None`` for samplers without ``select``).
        self.last_proposal: Proposal | None = None

    def observe(self, field, x: float, y: float, t: float) -> PointEvent:
        """Advance the point bookkeeping to ``t`` s at ``(x, y)`` m; on processing, measure and record."""
        event = self.points.update(x, y, t)
        if event.status is PointStatus.PROCESSED:
            p = event.point
            self.map.record(t, p.x, p.y, measure(field, p.x, p.y, self.params.sigma2, self.params.floor, self.rng))
        return event

    def target(self, x: float, y: float, t: float) -> SamplingPoint:
        """The current sampling point; a new one from the sampler (created at ``t`` s) if there is none."""
        if self.points.point is None:
            select = getattr(self.sampler, "select", None)
            if select is None:
                xy = self.sampler.propose(self.map, (x, y), self.level, self.rng)
            else:
                self.last_proposal = select(self.map, (x, y), self.level, self.rng)
                xy = (self.last_proposal.x, self.last_proposal.y)
            self.proposals += 1
            self.points.assign(xy[0], xy[1], t)
        return self.points.point
