"""Concentration levels: the on-level band and level validation (SPEC "How we measure").

Used by the samplers (what counts as "on the level") and by the metrics (the on-level share),
so it sits below both.
"""

from __future__ import annotations

import math

from .errors import InputError

#: Tolerance of "on level", in decades: |log10 c - log10 l| <= ON_LEVEL_DECADES.
ON_LEVEL_DECADES = 0.25


def level_log10(level: float) -> float:
    """A level in kg m-3 as log10, validated (a finite concentration > 0)."""
    if not (math.isfinite(level) and level > 0):
        raise InputError("level", level, "a concentration level > 0 kg m-3")
    return math.log10(level)
