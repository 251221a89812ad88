"""Georeferencing of a field: its metres in a CRS, and latitude/longitude grids made metric.

A :class:`Field` keeps its positions in metres on a regular grid (the scenario's
"metres from the corner"). Where the file said where on Earth it lies, the field carries a
:class:`GeoRef`: the metric coordinate reference system (as WKT) and the false origin, i.e.
the CRS coordinates of the grid's point ``(0, 0)``, so that

    CRS easting  = x + x_origin,    CRS northing = y + y_origin

and :meth:`GeoRef.to_lonlat` / :meth:`GeoRef.from_lonlat` map the field's metres to WGS84
longitude/latitude and back. Every transformation is pyproj's; none is written by hand.

Geographic (latitude/longitude) grids are projected to a local **azimuthal-equidistant**
projection (WGS84) centred on the middle of the file's area: distances from the centre are
true, and over a 10 km area the scale error elsewhere is below 1e-6. The projected area is
then resampled, in log10 space, to a regular metre grid inside it
(:func:`resample_geographic`), with its origin at the lower-left corner.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import InputError
from ..grid import Grid

#: Concentrations (kg m-3) at or below this are zero when interpolating in log10 space.
LOG_INTERP_FLOOR = 1e-40

WGS84 = "EPSG:4326"


@dataclass(frozen=True)
class GeoRef:
    """Where a field's metres lie on Earth.

    Attributes
    ----------
    crs_wkt:
        The projected (metric) CRS the field's coordinates are measured in, WKT2.
    x_origin, y_origin:
        The CRS coordinates (m) of the field's point ``(0, 0)`` (the false origin).
    source:
        How the CRS was found, in words (e.g. ``"EPSG:4326 latitude/longitude grid"``).
    """

    crs_wkt: str
    x_origin: float = 0.0
    y_origin: float = 0.0
    source: str = ""

    def __post_init__(self) -> None:
        crs = _crs(self.crs_wkt)
        if not crs.is_projected:
            raise InputError("georef.crs", crs.name, "a projected CRS in metres")
        for name in ("x_origin", "y_origin"):
            if not np.isfinite(getattr(self, name)):
                raise InputError(f"georef.{name}", getattr(self, name), "a finite coordinate in m")

    @classmethod
    def from_crs(cls, crs, x_origin: float = 0.0, y_origin: float = 0.0, source: str = "") -> "GeoRef":
        """A GeoRef from anything :class:`pyproj.CRS` accepts (``"EPSG:32632"``, WKT, PROJ string)."""
        return cls(parse_crs(crs).to_wkt(), float(x_origin), float(y_origin), source)

    @property
    def crs(self):
        """The CRS as a :class:`pyproj.CRS`."""
        return _crs(self.crs_wkt)

    @property
    def proj(self) -> str:
        """The CRS as a PROJ string (for people; the WKT is authoritative)."""
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # "you will likely lose information": we keep the WKT
            return self.crs.to_proj4()

    @property
    def name(self) -> str:
        """``"EPSG:nnnn"`` where the CRS has a code, else its name."""
        code = self.crs.to_epsg()
        return f"EPSG:{code}" if code else self.crs.name

    def to_lonlat(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """WGS84 longitude and latitude (degrees) of field positions ``(x, y)`` (m)."""
        x = np.asarray(x, dtype=float) + self.x_origin
        y = np.asarray(y, dtype=float) + self.y_origin
        return _transformer(self.crs_wkt, True).transform(x, y)

    def from_lonlat(self, lon, lat) -> tuple[np.ndarray, np.ndarray]:
        """Field positions ``(x, y)`` (m) of WGS84 longitude and latitude (degrees)."""
        x, y = _transformer(self.crs_wkt, False).transform(np.asarray(lon, dtype=float),
                                                           np.asarray(lat, dtype=float))
        return np.asarray(x) - self.x_origin, np.asarray(y) - self.y_origin


def to_lonlat(georef: GeoRef, x, y) -> tuple[np.ndarray, np.ndarray]:
    """WGS84 ``(lon, lat)`` of field positions ``(x, y)`` m (see :meth:`GeoRef.to_lonlat`)."""
    return _georef(georef).to_lonlat(x, y)


def from_lonlat(georef: GeoRef, lon, lat) -> tuple[np.ndarray, np.ndarray]:
    """Field positions ``(x, y)`` m of WGS84 ``(lon, lat)`` (see :meth:`GeoRef.from_lonlat`)."""
    return _georef(georef).from_lonlat(lon, lat)


def _georef(obj) -> GeoRef:
    """``obj`` itself, or a Field's georef."""
    georef = getattr(obj, "georef", obj)
    if not isinstance(georef, GeoRef):
        raise InputError("georef", type(obj).__name__, "a GeoRef or a Field with a georef")
    return georef


def parse_crs(crs, source: str | None = None):
    """``crs`` (EPSG code, WKT, PROJ string or pyproj.CRS) as a :class:`pyproj.CRS`."""
    from pyproj import CRS
    from pyproj.exceptions import CRSError

    try:
        return CRS.from_user_input(crs)
    except (CRSError, TypeError) as exc:
        raise InputError("crs", crs, f"a CRS pyproj understands, e.g. 'EPSG:32632' ({exc})",
                         source) from None


def is_metric(crs) -> bool:
    """True for a projected CRS whose axes are in metres."""
    if not crs.is_projected:
        return False
    units = {(a.unit_name or "").lower() for a in crs.axis_info}
    return units <= {"metre", "meter", "m"}


@lru_cache(maxsize=32)
def _crs(wkt: str):
    from pyproj import CRS

    return CRS.from_wkt(wkt)


@lru_cache(maxsize=32)
def _transformer(wkt: str, inverse: bool):
    from pyproj import Transformer

    crs = _crs(wkt)
    if inverse:
        return Transformer.from_crs(crs, WGS84, always_xy=True)
    return Transformer.from_crs(WGS84, crs, always_xy=True)


def local_projection(lon0: float, lat0: float):
    """Azimuthal-equidistant projection (WGS84, metres) centred on ``(lon0, lat0)``."""
    from pyproj import CRS

    return CRS.from_proj4(f"+proj=aeqd +lat_0={lat0:.8f} +lon_0={lon0:.8f} +x_0=0 +y_0=0 "
                          "+datum=WGS84 +units=m +no_defs")


# --- resampling a latitude/longitude grid ---------------------------------------------
def resample_geographic(lon: np.ndarray, lat: np.ndarray, values: np.ndarray, *,
                        cell: float | None = None, geographic_crs=WGS84,
                        source: str | None = None) -> tuple[Grid, np.ndarray, GeoRef, list[str]]:
    """Project a latitude/longitude grid to local metres and resample it on a regular grid.

    Parameters
    ----------
    lon, lat:
        Cell-centre longitudes and latitudes (degrees), 1-D, strictly increasing
        (rectilinear; the steps need not be constant).
    values:
        Concentration, kg m-3, shape ``(len(lat), len(lon))``, finite, >= 0.
    cell:
        Cell size of the metre grid (m); default the smaller native cell side at the
        centre of the area (no resolution is lost along either axis).
    geographic_crs:
        The CRS of ``lon``/``lat`` (default WGS84).

    The target grid is the largest axis-aligned rectangle, in the azimuthal-equidistant
    projection centred on the area, that lies inside the projected footprint of the file's
    cells; its origin ``(0, 0)`` is that rectangle's lower-left corner. Each target cell
    centre is mapped back to longitude/latitude (pyproj) and the field interpolated there
    bilinearly in log10 space (values at or below :data:`LOG_INTERP_FLOOR` count as zero).

    Returns the grid, its values, the GeoRef and a note saying what was done.
    """
    from pyproj import Transformer

    lon, lat = _checked_lonlat(lon, lat, source)
    # cell edges of the file's area
    lon_e = (lon[0] - (lon[1] - lon[0]) / 2, lon[-1] + (lon[-1] - lon[-2]) / 2)
    lat_e = (max(lat[0] - (lat[1] - lat[0]) / 2, -90.0), min(lat[-1] + (lat[-1] - lat[-2]) / 2, 90.0))
    lon_c, lat_c = (lon_e[0] + lon_e[1]) / 2, (lat_e[0] + lat_e[1]) / 2
    local = local_projection(lon_c, lat_c)
    forward = Transformer.from_crs(geographic_crs, local, always_xy=True)
    back = Transformer.from_crs(local, geographic_crs, always_xy=True)
    xmin, xmax, ymin, ymax = _inscribed_rectangle(forward, lon_e, lat_e)
    native_x, native_y = _native_cell(forward, lon, lat, lon_c, lat_c)
    if cell is None:
        cell = min(native_x, native_y)
        cell_note = f"the native size at the centre (cells there are {native_x:.4g} m x {native_y:.4g} m)"
    else:
        if not (np.isfinite(cell) and cell > 0):
            raise InputError("cell", cell, "a cell size > 0 m", source)
        cell = float(cell)
        cell_note = f"as asked (native cells at the centre are {native_x:.4g} m x {native_y:.4g} m)"
    nx, ny = int(np.floor((xmax - xmin) / cell + 1e-9)), int(np.floor((ymax - ymin) / cell + 1e-9))
    if nx < 2 or ny < 2:
        raise InputError("cell", cell, f"a cell size that fits at least 2 x 2 cells into the "
                         f"{xmax - xmin:.0f} m x {ymax - ymin:.0f} m projected area", source)
    if nx * ny > 25_000_000:
        raise InputError("cell", cell, f"a cell size giving at most 25 million cells "
                         f"(this one gives {nx} x {ny}); choose a larger cell", source)
    x_origin = (xmin + xmax) / 2 - nx * cell / 2
    y_origin = (ymin + ymax) / 2 - ny * cell / 2
    grid = Grid(cell / 2, cell / 2, cell, nx, ny)
    out = _log_linear_at(back, grid, x_origin, y_origin, lon, lat, values)
    georef = GeoRef(local.to_wkt(), float(x_origin), float(y_origin),
                    f"latitude/longitude grid ({parse_crs(geographic_crs).name}), projected")
    note = (f"projected latitude {lat[0]:.6g}..{lat[-1]:.6g}, longitude {lon[0]:.6g}..{lon[-1]:.6g} "
            f"with pyproj to an azimuthal-equidistant projection (WGS84) centred on "
            f"latitude {lat_c:.6f}, longitude {lon_c:.6f}, and resampled log-linearly to {nx} x {ny} cells of "
            f"{cell:.4g} m, {cell_note}; origin (0, 0) = lower-left corner of the projected area")
    return grid, out, georef, [note]


def _checked_lonlat(lon, lat, source: str | None) -> tuple[np.ndarray, np.ndarray]:
    """Longitudes and latitudes as arrays, after checking they form a rectilinear grid on Earth."""
    lon = np.asarray(lon, dtype=float)
    lat = np.asarray(lat, dtype=float)
    if lon.size < 2 or lat.size < 2:
        raise InputError("coordinates", f"{lat.size} x {lon.size} cells", "at least 2 x 2 cells", source)
    if not (np.all(np.diff(lon) > 0) and np.all(np.diff(lat) > 0)):
        raise InputError("coordinates", "longitude/latitude not strictly monotonic",
                         "strictly increasing or decreasing cell centres", source)
    if lat[0] < -90 or lat[-1] > 90:
        raise InputError("latitude", f"{lat[0]:g} .. {lat[-1]:g}", "degrees in [-90, 90]", source)
    if lon[0] < -180 or lon[-1] > 360:
        raise InputError("longitude", f"{lon[0]:g} .. {lon[-1]:g}", "degrees in [-180, 360]", source)
    if lon[-1] - lon[0] >= 360:
        raise InputError("longitude", f"{lon[0]:g} .. {lon[-1]:g}", "an area less than 360 degrees wide", source)
    return lon, lat


def _inscribed_rectangle(forward, lon_e, lat_e) -> tuple[float, float, float, float]:
    """The largest axis-aligned rectangle (m) inside the projected footprint of the area whose
    edges are ``lon_e`` x ``lat_e`` (degrees), from 257 points along each edge."""
    s = np.linspace(0.0, 1.0, 257)
    along_lat = lat_e[0] + s * (lat_e[1] - lat_e[0])
    along_lon = lon_e[0] + s * (lon_e[1] - lon_e[0])
    xw, _ = forward.transform(np.full_like(s, lon_e[0]), along_lat)
    xe, _ = forward.transform(np.full_like(s, lon_e[1]), along_lat)
    _, ys = forward.transform(along_lon, np.full_like(s, lat_e[0]))
    _, yn = forward.transform(along_lon, np.full_like(s, lat_e[1]))
    return float(np.max(xw)), float(np.min(xe)), float(np.max(ys)), float(np.min(yn))


def _native_cell(forward, lon, lat, lon_c: float, lat_c: float) -> tuple[float, float]:
    """The file's cell sides (m, along x and y) at the centre ``(lon_c, lat_c)`` of the area."""
    i = int(np.searchsorted(lon, lon_c).clip(1, lon.size - 1))
    j = int(np.searchsorted(lat, lat_c).clip(1, lat.size - 1))
    dlon, dlat = lon[i] - lon[i - 1], lat[j] - lat[j - 1]
    px, py = forward.transform(np.array([lon_c - dlon / 2, lon_c + dlon / 2, lon_c, lon_c]),
                               np.array([lat_c, lat_c, lat_c - dlat / 2, lat_c + dlat / 2]))
    return float(np.hypot(px[1] - px[0], py[1] - py[0])), float(np.hypot(px[3] - px[2], py[3] - py[2]))


def _log_linear_at(back, grid: Grid, x_origin: float, y_origin: float, lon, lat, values) -> np.ndarray:
    """``values`` on (lat, lon) interpolated bilinearly in log10 at ``grid``'s cell centres (shifted
    by the origin, mapped back to lon/lat with ``back``); at or below the floor counts as zero."""
    from scipy.interpolate import RegularGridInterpolator

    xx, yy = np.meshgrid(grid.x + x_origin, grid.y + y_origin)
    tlon, tlat = back.transform(xx.ravel(), yy.ravel())
    pts = np.column_stack([np.clip(tlat, lat[0], lat[-1]), np.clip(tlon, lon[0], lon[-1])])
    logv = np.log10(np.maximum(np.asarray(values, dtype=float), LOG_INTERP_FLOOR))
    out_log = RegularGridInterpolator((lat, lon), logv, method="linear")(pts).reshape(grid.shape)
    return np.where(out_log <= np.log10(LOG_INTERP_FLOOR) + 1e-9, 0.0, 10.0 ** out_log)


def choose_crs(crs, file_crs, src: str):
    """The CRS to use (the caller's wins over the file's) and a note."""
    if crs is not None:
        chosen = parse_crs(crs, src)
        if file_crs is not None and not chosen.equals(file_crs):
            return chosen, f"crs {chosen.name} as given (the file says {file_crs.name})"
        return chosen, f"crs {chosen.name} as given"
    if file_crs is not None:
        return file_crs, f"crs {file_crs.name} from the file"
    return None, None
