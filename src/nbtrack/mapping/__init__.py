"""The per-vehicle probabilistic map and sample sharing (paper III-A/B, SPEC decisions 1-3, 5).

- :class:`ProbabilisticMap` -- a vehicle's samples in a spatial index; cell statistics of log10
  concentration (information form) computed for the window a query needs.
- :class:`Window`, :class:`CellStats`, :class:`SampleView` -- what queries take and return.
- :class:`Estimator` (protocol), :class:`ImpactAreaEstimator`, :data:`WEIGHTINGS`,
  :func:`make_kernel` -- how samples become cell estimates (eq. 14 impact area).
- :func:`comm_components`, :class:`Exchange` -- sharing over the communication graph.
"""

from .estimate import (
    PAPER_D_IMP_M,
    PAPER_R_I,
    WEIGHTINGS,
    CellStats,
    Estimator,
    ImpactAreaEstimator,
    Kernel,
    SampleView,
    Window,
    decay_kernel,
    gaussian_kernel,
    half_width_cells,
    literal_kernel,
    make_kernel,
    stats_from_information,
)
from .map import ID_BITS, ProbabilisticMap, Sample, sample_id
from .sharing import COMM_RANGE_M, Exchange, comm_components

__all__ = [
    "PAPER_D_IMP_M", "PAPER_R_I", "WEIGHTINGS", "CellStats", "Estimator", "ImpactAreaEstimator", "Kernel", "SampleView", "Window",
    "decay_kernel", "gaussian_kernel", "half_width_cells", "literal_kernel", "make_kernel",
    "stats_from_information", "ID_BITS", "ProbabilisticMap", "Sample", "sample_id",
    "COMM_RANGE_M", "Exchange", "comm_components",
]
