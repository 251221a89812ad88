"""The true concentration field the UAVs fly in (paper Sec. III-A, IV-A; SPEC decision 10).

- :class:`Field` -- a concentration grid in kg m-3 with bilinear point queries
- :class:`PlumeField` -- the protocol of every true field, static or in time (``at(x, y, t)``,
  ``frame(t)``, ``span``, ``is_dynamic``); :class:`FramedField` -- frames in time (:mod:`.dynamic`);
  :class:`PuffField` -- the embedded Gaussian puff model in a time-varying wind (:mod:`.puff`)
- :func:`default_plume` -- the embedded Gaussian plume (:mod:`nbtrack.plume.gaussian`)
- :func:`read_field`, :func:`write_field` -- NetCDF (CF-style) and GeoTIFF in and out;
  :func:`write_series` -- a field in time as a CF NetCDF series (:mod:`.series` reads them)
- :func:`read_table` -- receptor tables and AERMOD PLOTFILEs, gridded (:mod:`.points`)
- :class:`GeoRef`, :func:`to_lonlat`, :func:`from_lonlat` -- a field's metres on Earth (:mod:`.geo`)
- :func:`write_contours`, :func:`contours_geojson` -- super-level sets as GeoJSON (:mod:`.contours`)
- the publication picture of a field: :func:`nbtrack.plots.plot_field`
"""

from .contours import contours_geojson, superlevel_geometry, write_contours, write_field_contours
from .dynamic import FramedField, ListFrames, at_time, span_warning
from .field import LOG_FLOOR, Field, LevelRegion, PlumeField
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
from .geo import GeoRef, from_lonlat, to_lonlat
from .io import read_field, write_field, write_series
from .points import grid_points, read_table
from .puff import PuffField

#: The paper's three concentration levels, kg m-3 (Sec. IV-A).
PAPER_LEVELS = (1e-7, 1e-6, 1e-5)

__all__ = [
    "DEFAULT_GRID", "DEFAULT_PLUME", "DEFAULT_START", "DEFAULT_START_AREA", "LOG_FLOOR",
    "PAPER_LEVELS", "STABILITY_CLASSES", "Field", "FramedField", "GaussianPlume", "GeoRef", "LevelRegion",
    "ListFrames", "PlumeField", "PuffField", "at_time", "span_warning",
    "briggs_sigmas", "contours_geojson", "default_plume", "from_lonlat", "gaussian_plume",
    "grid_points", "read_field", "read_table", "start_positions", "superlevel_geometry",
    "to_lonlat", "write_contours", "write_field", "write_field_contours", "write_series",
]
