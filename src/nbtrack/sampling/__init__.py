"""Sampling strategies (paper III-C) and the sampling-point bookkeeping (SPEC decision 4).

- :class:`SamplingParams` -- the paper's parameters, validated.
- :class:`Sampler` (protocol), :func:`make_sampler`, :data:`SAMPLERS` -- strategies by name
  (``paper``, ``paper-decay``, ``paper-gaussian``, ``random``).
- :class:`TwoStageSampler` with pluggable estimator and :class:`CandidateScore`.
- :class:`SamplingPoints`, :class:`PointStatus`, :func:`measure` -- points and the sensor.
- :class:`SamplingAgent` -- one vehicle's map + sampler + level + points + RNG, per step.
- :class:`TeamContext`, :func:`bind_team` -- what team-aware strategies know of the team.
- :mod:`nbtrack.sampling.harness` -- the single-vehicle sampler harness (``nbtrack ablate``).
"""

from .agent import SamplingAgent
from .baselines import TeamContext, bind_team
from .params import SamplingParams
from .points import PointEvent, PointStatus, SamplingPoint, SamplingPoints, measure
from .sampler import (
    SAMPLERS,
    CandidateScore,
    Proposal,
    RandomSampler,
    Sampler,
    TwoStageSampler,
    make_sampler,
    random_argmin,
    top_k_random_ties,
    variance_score,
)

__all__ = [
    "SamplingAgent", "SamplingParams", "PointEvent", "PointStatus", "SamplingPoint", "SamplingPoints", "measure",
    "SAMPLERS", "CandidateScore", "Proposal", "RandomSampler", "Sampler", "TwoStageSampler",
    "make_sampler", "random_argmin", "top_k_random_ties", "variance_score", "TeamContext", "bind_team",
]
