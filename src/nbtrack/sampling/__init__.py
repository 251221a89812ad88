"""Sampling strategies (paper III-C) and the sampling-point bookkeeping (SPEC decision 4).

Layers inside the package (each imports only those below it)::

    escort                       track-escort: inner vehicles escort an outer one
    track | baselines            the level follower `track`; straddle, lawnmower, follower
    two_stage                    the paper's two-stage sampler, `random`
    base                         Sampler protocol, registry, TeamContext, tie-breaking
    points                       sampling points (reached, processed, expired) and the sensor

Importing this package registers every strategy, so :func:`make_sampler` and :data:`SAMPLERS`
know them all. The per-step use of a sampler lives in :class:`nbtrack.sim.vehicle.Vehicle`.
"""

from . import baselines, escort, track, two_stage  # noqa: F401 -- registers the strategies
from .base import (
    SAMPLERS,
    TIE_TOL,
    CandidateScore,
    Sampler,
    TeamContext,
    bind_team,
    impact_estimator,
    make_sampler,
    new_map,
    random_argmin,
    register,
    top_k_random_ties,
)
from .points import PointEvent, PointStatus, SamplingPoint, SamplingPoints, measure
from .two_stage import Proposal, RandomSampler, TwoStageSampler, variance_score

__all__ = [
    "SAMPLERS", "TIE_TOL", "CandidateScore", "Sampler", "TeamContext", "bind_team", "impact_estimator",
    "make_sampler", "new_map", "random_argmin", "register", "top_k_random_ties", "PointEvent", "PointStatus",
    "SamplingPoint", "SamplingPoints", "measure", "Proposal", "RandomSampler", "TwoStageSampler",
    "variance_score",
]
