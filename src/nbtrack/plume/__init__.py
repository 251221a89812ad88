"""The true concentration field the UAVs fly in (paper Sec. III-A, IV-A; SPEC decision 10).

- :class:`Field` -- a concentration grid in kg m-3 with bilinear point queries
- :func:`default_plume` -- the embedded Gaussian plume (:mod:`nbtrack.plume.gaussian`)
- :func:`read_field`, :func:`write_field` -- NetCDF (CF-style) and GeoTIFF in and out
- the publication picture of a field: :func:`nbtrack.plots.plot_field`
"""

from .field import LOG_FLOOR, Field, LevelRegion
from .gaussian import (
    DEFAULT_GRID,
    DEFAULT_PLUME,
    DEFAULT_START,
    DEFAULT_START_AREA,
    STABILITY_CLASSES,
    GaussianPlume,
    briggs_sigmas,
    default_plume,
    gaussian_plume,
    start_positions,
)
from .io import read_field, write_field

#: The paper's three concentration levels, kg m-3 (Sec. IV-A).
PAPER_LEVELS = (1e-7, 1e-6, 1e-5)

__all__ = [
    "DEFAULT_GRID", "DEFAULT_PLUME", "DEFAULT_START", "DEFAULT_START_AREA", "LOG_FLOOR",
    "PAPER_LEVELS", "STABILITY_CLASSES", "Field", "GaussianPlume", "LevelRegion",
    "briggs_sigmas", "default_plume", "gaussian_plume", "read_field", "start_positions",
    "write_field",
]
