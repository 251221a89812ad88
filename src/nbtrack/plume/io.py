"""Concentration fields in and out: CF-style NetCDF and GeoTIFF (SPEC decision 10).

NetCDF (read and write)
    Dimensions ``y`` and ``x`` (any order; extra dimensions of length 1, e.g. a single
    time, are dropped), 1-D coordinate variables ``x`` and ``y`` in metres (projected,
    regular, strictly monotonic, square cells), and one data variable on ``(y, x)``
    with a ``units`` attribute: kg m-3, g m-3, mg m-3, µg m-3 (``ug m-3``) or ng m-3.
    Mixing ratios (ppm, ppb, ...) are refused: converting them needs a molar mass.
GeoTIFF (read and write; needs rasterio, the ``geotiff`` extra)
    Band 1, a north-up, axis-aligned geotransform with square pixels in metres, and a
    ``units`` tag (or the band's unit type) as above. Nodata cells are an error.

Every problem with a file raises :class:`nbtrack.errors.InputError` naming it.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .field import Field

NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf", ".cdf")
GEOTIFF_SUFFIXES = (".tif", ".tiff", ".gtiff")

#: Mass-concentration units we convert, as factors to kg m-3.
_MASS_PREFIX = {"kg": 1.0, "g": 1e-3, "mg": 1e-6, "ug": 1e-9, "µg": 1e-9, "μg": 1e-9,
                "mcg": 1e-9, "ng": 1e-12}
_PER_CUBIC_METRE = r"(?:/m\^?(?:\*\*)?3|m\^?(?:\*\*)?-3)"
_UNITS_RE = re.compile(r"^(kg|g|mg|ug|µg|μg|mcg|ng)" + _PER_CUBIC_METRE + r"$")
_MIXING_RATIO_RE = re.compile(r"^(ppm|ppb|ppt|pptv|ppmv|ppbv|mol/mol|molmol-1|1e-6|1e-9|%|percent)")
_ACCEPTED = "kg m-3, g m-3, mg m-3, ug m-3 (µg m-3) or ng m-3"
_METRE_UNITS = {"m", "metre", "meter", "metres", "meters"}
#: Relative tolerance on the spacing of coordinates (float32 files need some slack).
_SPACING_RTOL = 1e-5

_CONCENTRATION_NAMES = ("concentration", "conc", "c", "cmass", "mass_concentration")


# --- public API ---------------------------------------------------------------------
def read_field(path, variable: str | None = None) -> Field:
    """Read a concentration field (kg m-3) from a NetCDF or GeoTIFF file.

    Parameters
    ----------
    path:
        A ``.nc``/``.nc4``/``.cdf`` (NetCDF) or ``.tif``/``.tiff`` (GeoTIFF) file.
    variable:
        NetCDF only: the data variable to read. By default the only variable on
        ``(y, x)``, or among several the one named ``concentration`` (or whose
        ``standard_name`` mentions concentration).

    Raises
    ------
    InputError
        For a missing or unreadable file and every malformed content (units,
        coordinates, dimensions, NaN, negative values): the message names the problem.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("path", str(path), "an existing NetCDF or GeoTIFF file")
    suffix = path.suffix.lower()
    if suffix in GEOTIFF_SUFFIXES:
        return _read_geotiff(path)
    if suffix in NETCDF_SUFFIXES:
        return _read_netcdf(path, variable)
    raise InputError("path", str(path),
                     f"a file ending in one of {NETCDF_SUFFIXES + GEOTIFF_SUFFIXES}")


def write_field(field: Field, path) -> Path:
    """Write ``field`` to ``path``: CF-style NetCDF (``.nc``), or GeoTIFF (``.tif``).

    NetCDF stores the values as float64 (lossless) in variable ``concentration``
    with ``units = "kg m-3"`` and coordinates ``x``, ``y`` in m. Returns the path.
    """
    if not isinstance(field, Field):
        raise InputError("field", type(field).__name__, "an nbtrack.plume.Field")
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in NETCDF_SUFFIXES + GEOTIFF_SUFFIXES:
        raise InputError("path", str(path), "a .nc (NetCDF) or .tif (GeoTIFF) file name")
    if not path.parent.is_dir():
        raise InputError("path", str(path), "a file in an existing folder")
    try:
        if suffix in GEOTIFF_SUFFIXES:
            _write_geotiff(field, path)
        else:
            _write_netcdf(field, path)
    except OSError as exc:
        raise InputError("path", str(path), f"a writable file ({exc})") from None
    return path


# --- units -------------------------------------------------------------------------
def units_factor(units, source: str | None = None) -> float:
    """Factor that converts a mass concentration in ``units`` to kg m-3.

    Accepts the common spellings (``kg m-3``, ``kg/m3``, ``kg m^-3``, ``mg/m**3``...).
    Raises InputError for missing units, mixing ratios (ppm: needs a molar mass) and
    anything else.
    """
    if units is None or not str(units).strip():
        raise InputError("units", units, f"a units attribute: {_ACCEPTED}", source)
    text = str(units).strip().replace("m⁻³", "m-3").replace("m³", "m3")
    compact = re.sub(r"[\s.·*]+(?=m)|\s+", "", text)
    if _MIXING_RATIO_RE.match(compact.lower()):
        raise InputError(
            "units", units,
            f"a mass concentration ({_ACCEPTED}); a mixing ratio such as ppm needs the "
            "gas's molar mass M (and air temperature and pressure) to convert: "
            "c[kg m-3] = ppm * 1e-6 * M[kg/mol] * p / (R T); convert the file first",
            source)
    m = _UNITS_RE.match(compact)
    if not m:
        raise InputError("units", units, f"a mass concentration: {_ACCEPTED}", source)
    return _MASS_PREFIX[m.group(1)]


# --- NetCDF ------------------------------------------------------------------------
def _read_netcdf(path: Path, variable: str | None) -> Field:
    """Read and validate a CF-style NetCDF field."""
    import xarray as xr

    src = str(path)
    try:
        ds = xr.open_dataset(path, decode_times=False)
    except Exception as exc:  # xarray raises many types for a bad file
        raise InputError("file", src, f"a readable NetCDF file ({type(exc).__name__}: {exc})") from None
    with ds:
        da = _pick_variable(ds, variable, src)
        da = _to_yx(da, src)
        try:
            values = np.asarray(da.values, dtype=np.float64)
        except Exception as exc:
            raise InputError(da.name, "unreadable data", f"numeric values ({exc})", src) from None
        x, flip_x = _regular_axis(ds, "x", src)
        y, flip_y = _regular_axis(ds, "y", src)
        factor = units_factor(da.attrs.get("units"), f"{src}: variable {da.name!r}")
        description = _description(da, ds, src)
    if flip_x:
        values = values[:, ::-1]
    if flip_y:
        values = values[::-1, :]
    dx, dy = x[1] - x[0], y[1] - y[0]
    if not np.isclose(dx, dy, rtol=_SPACING_RTOL, atol=0.0):
        raise InputError("coordinates", f"dx = {dx:g} m, dy = {dy:g} m", "square cells (dx == dy)", src)
    grid = Grid(float(x[0]), float(y[0]), float(dx), len(x), len(y))
    return _field(grid, values * factor, description, src)


def _pick_variable(ds, variable: str | None, src: str):
    """The concentration data variable of ``ds``."""
    if variable is not None:
        if variable not in ds.data_vars:
            raise InputError("variable", variable, f"one of {sorted(map(str, ds.data_vars))}", src)
        return ds[variable]
    on_grid = [name for name, v in ds.data_vars.items() if {"x", "y"} <= set(v.dims)]
    if not on_grid:
        found = {str(n): tuple(map(str, v.dims)) for n, v in ds.data_vars.items()}
        raise InputError("variable", found or None,
                         "a concentration variable on dimensions (y, x) (x, y in metres)", src)
    if len(on_grid) == 1:
        return ds[on_grid[0]]
    named = [n for n in on_grid if str(n).lower() in _CONCENTRATION_NAMES
             or "concentration" in str(ds[n].attrs.get("standard_name", "")).lower()]
    if len(named) == 1:
        return ds[named[0]]
    raise InputError("variable", sorted(map(str, on_grid)),
                     "a single concentration variable; name the one to read", src)


def _to_yx(da, src: str):
    """``da`` with dims exactly ``(y, x)``; length-1 extra dims are dropped."""
    if not {"x", "y"} <= set(da.dims):
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)),
                         "a field on dimensions (y, x) (x, y in metres)", src)
    extra = [d for d in da.dims if d not in ("x", "y")]
    long_extra = {str(d): int(da.sizes[d]) for d in extra if da.sizes[d] != 1}
    if long_extra:
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)),
                         f"a 2-D field on (y, x); select one index of {long_extra} first", src)
    return da.squeeze(extra, drop=True).transpose("y", "x")


def _regular_axis(ds, name: str, src: str) -> tuple[np.ndarray, bool]:
    """Coordinate ``name`` (m) in increasing order, and whether it was decreasing."""
    if name not in ds.coords:
        raise InputError(f"coordinate {name}", None, f"a 1-D coordinate variable {name} in metres", src)
    c = ds.coords[name]
    units = c.attrs.get("units")
    if units is not None and str(units).strip().lower() not in _METRE_UNITS:
        raise InputError(f"{name}.units", units, "metres ('m'): a projected grid, not degrees", src)
    try:
        v = np.asarray(c.values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"coordinate {name}", str(c.dtype), "numeric coordinates in m", src) from None
    if v.ndim != 1 or v.size < 2:
        raise InputError(f"coordinate {name}", f"shape {v.shape}", "at least 2 cell centres", src)
    if not np.isfinite(v).all():
        raise InputError(f"coordinate {name}", "NaN or infinite values", "finite coordinates in m", src)
    step = np.diff(v)
    if not ((step > 0).all() or (step < 0).all()):
        i = int(np.argmax(np.sign(step) != np.sign(step[0])))
        raise InputError(f"coordinate {name}", f"not monotonic at index {i + 1}",
                         "strictly increasing or decreasing cell centres", src)
    flip = bool(step[0] < 0)
    if flip:
        v, step = v[::-1], -step[::-1]
    spacing = (v[-1] - v[0]) / (v.size - 1)
    worst = float(np.max(np.abs(step - spacing)))
    if worst > _SPACING_RTOL * spacing:
        raise InputError(f"coordinate {name}", f"irregular spacing ({step.min():g} .. {step.max():g} m)",
                         "a regular grid (constant spacing)", src)
    return v[0] + spacing * np.arange(v.size), flip


def _description(da, ds, src: str) -> str:
    """Human description of a field read from ``src``."""
    text = (ds.attrs.get("description") or da.attrs.get("long_name") or ds.attrs.get("title")
            or str(da.name))
    return f"{text} (from {src})"


def _write_netcdf(field: Field, path: Path) -> None:
    """CF-style NetCDF4 file, float64, lossless."""
    import xarray as xr

    g = field.grid
    coord_attrs = {"units": "m"}
    ds = xr.Dataset(
        {"concentration": (("y", "x"), field.values, {
            "units": Field.units, "long_name": "ground-level mass concentration",
            "standard_name": "mass_concentration_in_air"})},
        coords={
            "x": ("x", g.x, {**coord_attrs, "axis": "X", "standard_name": "projection_x_coordinate",
                            "long_name": "x of cell centre"}),
            "y": ("y", g.y, {**coord_attrs, "axis": "Y", "standard_name": "projection_y_coordinate",
                            "long_name": "y of cell centre"}),
        },
        attrs={"Conventions": "CF-1.8", "title": "nbtrack concentration field",
               "description": field.description, "source": "nbtrack"},
    )
    encoding = {"concentration": {"zlib": True, "complevel": 4, "_FillValue": None},
                "x": {"_FillValue": None}, "y": {"_FillValue": None}}
    ds.to_netcdf(path, engine="netcdf4", encoding=encoding)


# --- GeoTIFF -----------------------------------------------------------------------
def _rasterio(src: str):
    """The rasterio module, or an InputError saying how to install it."""
    try:
        import rasterio
    except ImportError:
        raise InputError("file", src, "a NetCDF file, or install GeoTIFF support: "
                         "pip install 'nbtrack[geotiff]' (rasterio)") from None
    return rasterio


def _read_geotiff(path: Path) -> Field:
    """Read band 1 of a north-up GeoTIFF with square metre pixels and a units tag."""
    src = str(path)
    rasterio = _rasterio(src)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)  # checked below
            with rasterio.open(path) as ds:
                t, crs, nodata = ds.transform, ds.crs, ds.nodata
                units = ds.tags(1).get("units") or ds.tags().get("units") or (ds.units[0] or None)
                values = ds.read(1).astype(np.float64)
                description = ds.tags().get("description") or ds.descriptions[0] or path.name
    except rasterio.errors.RasterioError as exc:
        raise InputError("file", src, f"a readable GeoTIFF ({exc})") from None
    if t.is_identity and crs is None:
        raise InputError("transform", "none (not georeferenced)",
                         "a georeferenced GeoTIFF (geotransform in metres)", src)
    if t.b != 0 or t.d != 0:
        raise InputError("transform", tuple(t)[:6], "a north-up grid without rotation", src)
    if not np.isclose(abs(t.a), abs(t.e), rtol=_SPACING_RTOL, atol=0.0):
        raise InputError("pixel size", (t.a, t.e), "square pixels", src)
    if crs is not None and (not crs.is_projected or (crs.linear_units or "").lower() not in
                            _METRE_UNITS | {"metre", "meter"}):
        raise InputError("crs", str(crs), "a projected CRS in metres (or none)", src)
    if nodata is not None:
        hole = np.isnan(values) if np.isnan(nodata) else values == nodata
        if hole.any():
            raise InputError("values", f"{int(hole.sum())} nodata cells", "a value in every cell", src)
    factor = units_factor(units, src)
    values, grid = _north_up_to_grid(values, t)
    return _field(grid, values * factor, f"{description} (from {src})", src)


def _north_up_to_grid(values: np.ndarray, t) -> tuple[np.ndarray, Grid]:
    """Rows ordered by increasing y and the Grid of their cell centres for transform ``t``."""
    ny, nx = values.shape
    dx = abs(t.a)
    if t.a < 0:
        values = values[:, ::-1]
    x0 = min(t.c, t.c + t.a * nx) + dx / 2
    if t.e < 0:
        values = values[::-1, :]
    y0 = min(t.f, t.f + t.e * ny) + dx / 2
    return values, Grid(float(x0), float(y0), float(dx), nx, ny)


def _write_geotiff(field: Field, path: Path) -> None:
    """North-up float64 GeoTIFF with a ``units = kg m-3`` tag (no CRS)."""
    rasterio = _rasterio(str(path))
    from rasterio.transform import Affine

    g = field.grid
    transform = Affine(g.dx, 0.0, g.xmin, 0.0, -g.dx, g.ymax)  # north-up: first row at ymax
    with rasterio.open(path, "w", driver="GTiff", width=g.nx, height=g.ny, count=1,
                       dtype="float64", transform=transform) as ds:
        ds.write(field.values[::-1, :], 1)
        ds.update_tags(units=Field.units, description=field.description)
        ds.update_tags(1, units=Field.units)


def _field(grid: Grid, values: np.ndarray, description: str, src: str) -> Field:
    """A Field, with the file named in any validation error."""
    try:
        return Field(grid, values, description)
    except InputError as exc:
        raise InputError(exc.field, exc.value, exc.allowed, src) from None
