"""Concentration fields in and out: NetCDF, GeoTIFF and receptor tables (SPEC decision 10, issue 15).

NetCDF (read and write)
    A data variable on two horizontal dimensions: ``x``/``y`` in metres (projected; regular
    to within 1 % of the spacing, which is snapped) or latitude/longitude in degrees
    (projected with pyproj and resampled, :mod:`nbtrack.plume.geo`). Axes are found by CF
    attributes (cf-xarray: ``axis``, ``standard_name``, ``units = degrees_north`` ...) and
    else by name. Length-1 dimensions (time, levels, z, band) are squeezed; a vertical
    dimension with several heights needs ``height=``.
    Units: see :mod:`nbtrack.plume.units`.
    A time dimension with several frames makes a field in time (:func:`nbtrack.plume.series.
    read_series`: CF time units, ``time_bnds``, frames read lazily one at a time).
GeoTIFF (read and write; needs rasterio, the ``geotiff`` extra)
    Band 1, a north-up, axis-aligned geotransform; square pixels in metres (a projected
    CRS, or none), or a geographic CRS (EPSG:4326 ...), which is projected like a NetCDF
    latitude/longitude grid. A ``units`` tag (or the band's unit type, or ``units=``).
Receptor tables (read): CSV/whitespace tables and AERMOD PLOTFILEs, gridded by
    :mod:`nbtrack.plume.points`.

Every read records what it did in ``Field.notes`` (and in its description). Every problem
raises :class:`nbtrack.errors.InputError` naming it.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import Grid
from . import units as _units
from .field import Field
from .geo import LOG_INTERP_FLOOR, GeoRef, choose_crs, is_metric, parse_crs, resample_geographic
from .units import convert_noted

NETCDF_SUFFIXES = (".nc", ".nc4", ".netcdf", ".cdf")
GEOTIFF_SUFFIXES = (".tif", ".tiff", ".gtiff")
TABLE_SUFFIXES = (".csv", ".tsv", ".txt", ".dat", ".xyz", ".plt", ".plot")

_ACCEPTED = _units.ACCEPTED
_METRE_UNITS = {"m", "metre", "meter", "metres", "meters"}
_DEGREE_UNITS = {"degrees", "degree", "deg", "degrees_east", "degree_east", "degrees_e", "degree_e",
                 "degreese", "degreee", "degrees_north", "degree_north", "degrees_n", "degree_n",
                 "degreesn", "degreen"}
#: Coordinates deviating from a regular grid by at most this fraction of the spacing are snapped.
SNAP_TOLERANCE = 0.01
#: Deviations below this fraction of the spacing are rounding noise: snapped without a note.
_SILENT_SNAP = 1e-6

_CONCENTRATION_NAMES = ("concentration", "conc", "c", "cmass", "mass_concentration")
_NAME_ROLES = {
    "x": "x", "easting": "x", "east": "x", "x_m": "x", "projection_x_coordinate": "x",
    "y": "y", "northing": "y", "north": "y", "y_m": "y", "projection_y_coordinate": "y",
    "lon": "lon", "longitude": "lon", "long": "lon", "nav_lon": "lon", "xlon": "lon",
    "lat": "lat", "latitude": "lat", "nav_lat": "lat", "xlat": "lat",
    "z": "z", "level": "z", "levels": "z", "lev": "z", "height": "z", "heights": "z",
    "altitude": "z", "alt": "z", "zlev": "z", "elevation": "z", "height_agl": "z",
    "time": "t", "t": "t", "times": "t", "frame": "t", "date": "t",
    "band": "band",
}


# --- public API ---------------------------------------------------------------------
def read_field(path, variable: str | None = None, *, height: float | None = None,
               cell: float | None = None, crs=None, units: str | None = None,
               molar_mass: float | None = None, temperature: float | None = None,
               pressure: float | None = None):
    """Read a concentration field (kg m-3) from a NetCDF, GeoTIFF or receptor-table file.

    A NetCDF variable with a time dimension of several frames is read as a
    :class:`~nbtrack.plume.FramedField` (:func:`nbtrack.plume.series.read_series`), else a
    :class:`~nbtrack.plume.Field`.

    Parameters
    ----------
    path:
        ``.nc``/``.nc4``/``.cdf`` (NetCDF), ``.tif``/``.tiff`` (GeoTIFF), or a receptor
        table ``.csv``/``.txt``/``.dat``/``.tsv``/``.xyz``/``.plt``/``.plot`` (CSV or
        whitespace columns x, y, concentration; AERMOD PLOTFILE).
    variable:
        The data variable (NetCDF) or concentration column (table) to read. By default
        the only one on the grid, else the one with concentration units, else the one
        whose name, ``standard_name`` or ``long_name`` says concentration.
    height:
        Flight level (m) where the file has a vertical dimension with several heights:
        picked, or interpolated log-linearly between the two nearest.
    cell:
        Cell size (m) of the grid made from latitude/longitude data or receptor points
        (default: the native cell at the centre, or the receptors' median spacing).
    crs:
        The CRS of the file's coordinates where the file does not say (e.g.
        ``"EPSG:32632"`` for a UTM AERMOD table); overrides the file's.
    units:
        The concentration units where the file does not say (overrides the file's).
    molar_mass, temperature, pressure:
        For mixing ratios by volume (ppm, ppb, ppt): molar mass in g/mol, air temperature
        in K (default 298.15) and pressure in Pa (default 101325).

    The returned Field's ``notes`` (also appended to its ``description``) say what was
    done: variable chosen, dimensions squeezed, snapping, projection and cell, units.

    Raises
    ------
    InputError
        For a missing or unreadable file and every malformed or ambiguous content: one
        line naming the problem, the value and what is allowed.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("path", str(path), "an existing NetCDF, GeoTIFF or receptor-table file")
    opts = dict(height=height, cell=cell, crs=crs, units=units, molar_mass=molar_mass,
                temperature=temperature, pressure=pressure)
    suffix = path.suffix.lower()
    if suffix in GEOTIFF_SUFFIXES:
        return _read_geotiff(path, **opts)
    if suffix in NETCDF_SUFFIXES:
        return _read_netcdf(path, variable, **opts)
    if suffix in TABLE_SUFFIXES:
        from .points import read_table

        opts.pop("height")
        return read_table(path, column=variable, **opts)
    raise InputError("path", str(path),
                     f"a file ending in one of {NETCDF_SUFFIXES + GEOTIFF_SUFFIXES + TABLE_SUFFIXES}")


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


#: The time units :func:`write_series` writes (field time 0 = this date).
SERIES_TIME_UNITS = "seconds since 2000-01-01 00:00:00"


def write_series(field, times, path, *, window: float | None = None, window_samples: int = 5,
                 dtype: str = "f8") -> Path:
    """Write the frames of ``field`` (anything with ``frame(t)``) at field times ``times`` s into a CF
    NetCDF ``path``, one frame at a time (module doc). With ``window`` (s), frame ``i`` is the mean of
    ``window_samples`` frames over ``[t_i - window, t_i]`` (midpoint rule), time-stamped ``t_i`` with
    ``time_bnds`` ``[t_i - window, t_i]``. ``dtype`` ``"f8"`` (lossless) or ``"f4"``. Times are written as
    :data:`SERIES_TIME_UNITS`; :func:`read_field` reads the file back as a series
    (:mod:`nbtrack.plume.series`). Returns the path."""
    import netCDF4

    from .dynamic import check_times

    path = Path(path)
    t = check_times(times, name="times")
    if window is not None and not (np.isfinite(window) and window > 0):
        raise InputError("window", window, "a window length > 0 s")
    if int(window_samples) < 1:
        raise InputError("window_samples", window_samples, "at least 1 frame per window")
    if dtype not in ("f4", "f8"):
        raise InputError("dtype", dtype, "'f4' or 'f8'")
    if not path.parent.is_dir():
        raise InputError("path", str(path), "a file in an existing folder")
    grid = field.grid
    skeleton = cf_dataset(grid, {}, getattr(field, "georef", None))
    try:
        nc = netCDF4.Dataset(path, "w", format="NETCDF4")
    except OSError as exc:
        raise InputError("path", str(path), f"a writable file ({exc})") from None
    with nc:
        nc.setncatts({**skeleton.attrs, "title": "nbtrack concentration field in time",
                      "description": getattr(field, "description", "")})
        nc.createDimension("time", None)
        nc.createDimension("y", grid.ny)
        nc.createDimension("x", grid.nx)
        tv = nc.createVariable("time", "f8", ("time",))
        tv.setncatts({"units": SERIES_TIME_UNITS, "calendar": "standard", "standard_name": "time", "axis": "T"})
        if window is not None:
            nc.createDimension("nv", 2)
            tv.bounds = "time_bnds"
            bv = nc.createVariable("time_bnds", "f8", ("time", "nv"))
        for name in ("x", "y") + (("crs",) if "crs" in skeleton else ()):
            var = skeleton[name]
            v = nc.createVariable(name, var.dtype, var.dims)
            v.setncatts(dict(var.attrs))
            v[...] = var.values
        cv = nc.createVariable("concentration", dtype, ("time", "y", "x"), zlib=False,
                               chunksizes=(1, grid.ny, grid.nx))
        cv.setncatts({"units": Field.units, "long_name": "ground-level mass concentration",
                      "standard_name": "mass_concentration_in_air",
                      **({"grid_mapping": "crs"} if "crs" in skeleton else {}),
                      **({"cell_methods": "time: mean"} if window is not None else {})})
        for i, ti in enumerate(t):
            if window is None:
                values = field.frame(float(ti)).values
            else:
                sub = ti - window + (np.arange(window_samples) + 0.5) * window / window_samples
                values = np.mean([field.frame(float(s)).values for s in sub], axis=0)
                bv[i] = (ti - window, ti)
            cv[i] = values
            tv[i] = ti
    return path


# --- units -------------------------------------------------------------------------
def units_factor(units, source: str | None = None, *, molar_mass: float | None = None,
                 temperature: float | None = None, pressure: float | None = None) -> float:
    """Factor that converts a concentration in ``units`` to kg m-3.

    Accepts the common spellings of mass concentrations (``kg m-3``, ``kg/m3``,
    ``µg/m³``, ``ug m-3``, ``mg/m**3``...) and, with ``molar_mass`` (g/mol), mixing
    ratios by volume (ppm, ppb, ppt); see :mod:`nbtrack.plume.units`. Raises InputError
    for missing units, mixing ratios without a molar mass and anything else.
    """
    return _units.conversion(units, source, molar_mass=molar_mass, temperature=temperature,
                             pressure=pressure)[0]


# --- NetCDF ------------------------------------------------------------------------
def _read_netcdf(path: Path, variable: str | None, *, height=None, cell=None, crs=None, units=None,
                 molar_mass=None, temperature=None, pressure=None, time_index: int | None = None):
    """Read and validate a NetCDF field (metres or latitude/longitude); frame ``time_index`` of a
    time dimension, or, where the variable has several frames and no index is given, the whole
    series as a :class:`~nbtrack.plume.FramedField` (:mod:`nbtrack.plume.series`)."""
    import xarray as xr

    src = str(path)
    try:
        ds = xr.open_dataset(path, decode_times=False)
    except Exception as exc:  # xarray raises many types for a bad file
        raise InputError("file", src, f"a readable NetCDF file ({type(exc).__name__}: {exc})") from None
    notes: list[str] = []
    with ds:
        roles = _dim_roles(ds)
        da, why = _pick_variable(ds, variable, roles, src)
        if why:
            notes.append(why)
        frames = [str(d) for d in da.dims if roles.get(str(d)) == "t" and da.sizes[d] > 1]
        if frames and time_index is None:
            from .series import read_series

            return read_series(path, ds, da, frames, _read_netcdf, variable, dict(
                height=height, cell=cell, crs=crs, units=units, molar_mass=molar_mass,
                temperature=temperature, pressure=pressure))
        if frames:
            da = da.isel({frames[0]: int(time_index)}, drop=True)
        da = _reduce_dims(da, ds, roles, height, src, notes)
        xdim, ydim = _horizontal(da, roles, src)
        geographic = _is_geographic(ds, xdim, ydim, roles, src)
        da = da.transpose(ydim, xdim)
        try:
            values = np.asarray(da.values, dtype=np.float64)
        except Exception as exc:
            raise InputError(da.name, "unreadable data", f"numeric values ({exc})", src) from None
        file_units = da.attrs.get("units")
        description = _description(da, ds, src)
        file_crs, origin = _grid_mapping_crs(ds, da, src)
        if geographic:
            lon, flip_x = _monotonic_axis(ds, xdim, src)
            lat, flip_y = _monotonic_axis(ds, ydim, src)
        else:
            x, flip_x, dev_x = _regular_axis(ds, xdim, src)
            y, flip_y, dev_y = _regular_axis(ds, ydim, src)
    if flip_x:
        values = values[:, ::-1]
    if flip_y:
        values = values[::-1, :]
    values = convert_noted(values, file_units, f"{src}: variable {da.name!r}", notes, units=units,
                      molar_mass=molar_mass, temperature=temperature, pressure=pressure)
    _check_values(values, src)
    crs_obj, crs_note = choose_crs(crs, file_crs, src)
    if geographic:
        if crs_obj is not None and not crs_obj.is_geographic:
            raise InputError("crs", crs_obj.name, "a geographic CRS (the coordinates are degrees)", src)
        grid, values, georef, more = resample_geographic(
            lon, lat, values, cell=cell, geographic_crs=crs_obj or "EPSG:4326", source=src)
        notes.extend(more)
    else:
        dx, dy = x[1] - x[0], y[1] - y[0]
        n = max(len(x), len(y))
        if abs(dx - dy) * n > SNAP_TOLERANCE * min(dx, dy):
            raise InputError("coordinates", f"dx = {dx:g} m, dy = {dy:g} m", "square cells (dx == dy)", src)
        for name, dev in ((xdim, dev_x), (ydim, dev_y)):
            if dev > _SILENT_SNAP:
                notes.append(f"coordinate {name} snapped to a regular {dx:g} m spacing (largest deviation "
                             f"{dev:.2g} of the spacing; up to {SNAP_TOLERANCE:g} is snapped)")
        if dy != dx and abs(dx - dy) > _SILENT_SNAP * dx:
            notes.append(f"cells made square: dx = {dx:g} m, dy = {dy:g} m -> {dx:g} m")
        georef = None
        if crs_obj is not None:
            georef = _metric_georef(crs_obj, src)
            if origin is not None and crs is None:  # written by write_field: back to metres from the corner
                x, y = x - origin[0], y - origin[1]
                georef = GeoRef(georef.crs_wkt, origin[0], origin[1], georef.source)
        grid = Grid(float(x[0]), float(y[0]), float(dx), len(x), len(y))
        if cell is not None:
            notes.append(f"cell={cell:g} ignored: the file is already a regular metre grid of {dx:g} m")
    if crs_note:
        notes.append(crs_note)
    return _field(grid, values, description, src, georef=georef, notes=notes)


def _dim_roles(ds) -> dict[str, str]:
    """Role of each dimension: x, y (metres), lon, lat, z (vertical), t (time), band; by CF attributes, then by name."""
    roles: dict[str, str] = {}
    try:
        import cf_xarray  # noqa: F401  (registers the .cf accessor)

        axes, coords = ds.cf.axes, ds.cf.coordinates
        for key, role in (("longitude", "lon"), ("latitude", "lat"), ("vertical", "z"), ("time", "t")):
            for name in coords.get(key, []):
                roles.setdefault(str(name), role)
        for key, role in (("X", "x"), ("Y", "y"), ("Z", "z"), ("T", "t")):
            for name in axes.get(key, []):
                roles.setdefault(str(name), role)
    except Exception:  # cf-xarray missing or confused by odd attributes: names decide
        pass
    for dim in ds.dims:
        dim = str(dim)
        if dim in roles:
            continue
        role = _NAME_ROLES.get(dim.lower())
        if role is None and dim in ds.coords:
            u = str(ds.coords[dim].attrs.get("units", "")).strip().lower()
            role = {"degrees_east": "lon", "degree_east": "lon", "degrees_north": "lat",
                    "degree_north": "lat"}.get(u)
        if role is not None:
            roles[dim] = role
    # a coordinate variable whose dimension has another name (cf-xarray reports variables)
    return {str(d): r for d, r in roles.items()}


def _horizontal_dims(dims, roles) -> tuple[str | None, str | None]:
    """The x-like (x or lon) and y-like (y or lat) dimension among ``dims``."""
    xs = [d for d in dims if roles.get(str(d)) in ("x", "lon")]
    ys = [d for d in dims if roles.get(str(d)) in ("y", "lat")]
    return (str(xs[0]) if len(xs) == 1 else None), (str(ys[0]) if len(ys) == 1 else None)


def _pick_variable(ds, variable: str | None, roles, src: str):
    """The concentration data variable of ``ds``, and a note on how it was chosen."""
    if variable is not None:
        if variable not in ds.data_vars:
            raise InputError("variable", variable, f"one of {sorted(map(str, ds.data_vars))}", src)
        return ds[variable], None
    on_grid = [str(n) for n, v in ds.data_vars.items() if None not in _horizontal_dims(v.dims, roles)]
    if not on_grid:
        found = {str(n): tuple(map(str, v.dims)) for n, v in ds.data_vars.items()}
        raise InputError("variable", found or None,
                         "a concentration variable on dimensions (y, x) (x, y in metres, or "
                         "latitude/longitude)", src)
    if len(on_grid) == 1:
        return ds[on_grid[0]], None
    with_units = [n for n in on_grid if _units.is_concentration(ds[n].attrs.get("units"))]
    if len(with_units) == 1:
        return ds[with_units[0]], (f"variable {with_units[0]!r} chosen: the only one of "
                                   f"{on_grid} with concentration units")
    pool = with_units or on_grid
    named = [n for n in pool if n.lower() in _CONCENTRATION_NAMES or any(
        "concentration" in str(ds[n].attrs.get(a, "")).lower() for a in ("standard_name", "long_name"))]
    if len(named) == 1:
        return ds[named[0]], (f"variable {named[0]!r} chosen: the only one of {pool} whose name, "
                              "standard_name or long_name says concentration")
    raise InputError("variable", sorted(named or pool),
                     "a single concentration variable; several qualify: choose one with "
                     "variable='NAME' (nbtrack plume/run --variable NAME)", src)


def _reduce_dims(da, ds, roles, height, src: str, notes: list[str]):
    """``da`` on its two horizontal dimensions: length-1 dims squeezed, a height picked."""
    xdim, ydim = _horizontal_dims(da.dims, roles)
    extra = [str(d) for d in da.dims if str(d) not in (xdim, ydim)]
    squeezed = [d for d in extra if da.sizes[d] == 1]
    long = {d: int(da.sizes[d]) for d in extra if da.sizes[d] != 1}
    if squeezed:
        da = da.squeeze(squeezed, drop=True)
        notes.append("squeezed length-1 dimension" + ("s " if len(squeezed) > 1 else " ")
                     + ", ".join(squeezed))
    times = [d for d in long if roles.get(d) == "t"]
    if times:
        d = times[0]
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)),
                         f"at most one time dimension ({d!r} holds {long[d]} more frames); select "
                         "one index of it first", src)
    vertical = [d for d in long if roles.get(d) == "z"]
    others = {d: n for d, n in long.items() if d not in vertical}
    if others:
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)),
                         f"a 2-D field on (y, x); select one index of {others} first", src)
    if len(vertical) > 1:
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)), "at most one vertical dimension", src)
    if vertical:
        da = _at_height(da, ds, vertical[0], height, src, notes)
    elif height is not None:
        notes.append(f"height={height:g} ignored: the file has a single level")
    return da


def _at_height(da, ds, dim: str, height, src: str, notes: list[str]):
    """``da`` at ``height`` m along vertical dimension ``dim`` (picked or log-linear between levels)."""
    if dim in ds.coords:
        try:
            z = np.asarray(ds.coords[dim].values, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"coordinate {dim}", str(ds.coords[dim].dtype), "numeric heights in m", src) from None
        u = str(ds.coords[dim].attrs.get("units", "m")).strip().lower()
        if u in ("km", "kilometre", "kilometer", "kilometres", "kilometers"):
            z = z * 1000.0
        elif u not in _METRE_UNITS | {""}:
            raise InputError(f"{dim}.units", ds.coords[dim].attrs.get("units"),
                             "heights in m (or km) above ground", src)
    else:
        raise InputError(f"coordinate {dim}", None, f"a coordinate variable {dim} giving the heights in m", src)
    listing = ", ".join(f"{v:g}" for v in z) + " m"
    if height is None:
        raise InputError(f"{da.name}.{dim}", f"{z.size} heights ({listing})",
                         "one height: give height=M (nbtrack plume --height M) to pick one or "
                         "interpolate log-linearly between them", src)
    h = float(height)
    exact = np.flatnonzero(np.isclose(z, h, rtol=0, atol=1e-6 * max(1.0, abs(h))))
    if exact.size:
        notes.append(f"height {h:g} m picked from {dim} ({listing})")
        return da.isel({dim: int(exact[0])}, drop=True)
    below, above = z[z < h], z[z > h]
    if not below.size or not above.size:
        raise InputError("height", h, f"a height within the file's {dim} ({listing})", src)
    i0, i1 = int(np.flatnonzero(z == below.max())[0]), int(np.flatnonzero(z == above.min())[0])
    w = (h - z[i0]) / (z[i1] - z[i0])
    lo = np.log10(np.maximum(np.asarray(da.isel({dim: i0}).values, dtype=float), LOG_INTERP_FLOOR))
    hi = np.log10(np.maximum(np.asarray(da.isel({dim: i1}).values, dtype=float), LOG_INTERP_FLOOR))
    mixed = (1.0 - w) * lo + w * hi
    out = da.isel({dim: i0}, drop=True).copy(data=np.where(
        mixed <= np.log10(LOG_INTERP_FLOOR) + 1e-9, 0.0, 10.0 ** mixed))
    notes.append(f"interpolated log-linearly to height {h:g} m between {z[i0]:g} m and {z[i1]:g} m "
                 f"of {dim} ({listing})")
    return out


def _horizontal(da, roles, src: str) -> tuple[str, str]:
    xdim, ydim = _horizontal_dims(da.dims, roles)
    if xdim is None or ydim is None or da.ndim != 2:
        raise InputError(f"{da.name}.dims", tuple(map(str, da.dims)),
                         "a field on dimensions (y, x) (x, y in metres, or latitude/longitude)", src)
    return xdim, ydim


def _units_of(ds, dim: str) -> str:
    if dim not in ds.coords:
        return ""
    return str(ds.coords[dim].attrs.get("units", "")).strip().lower()


def _is_geographic(ds, xdim: str, ydim: str, roles, src: str) -> bool:
    """True for longitude/latitude axes in degrees; mixed degrees and metres are refused."""
    deg = {d: (_units_of(ds, d) in _DEGREE_UNITS) or (roles.get(d) in ("lon", "lat") and not _units_of(ds, d))
           for d in (xdim, ydim)}
    if deg[xdim] and deg[ydim]:
        return True
    for d, other in ((xdim, ydim), (ydim, xdim)):
        if deg[d]:
            raise InputError(f"{d}.units", ds.coords[d].attrs.get("units") if d in ds.coords else None,
                             f"metres ('m') like {other}, or both axes in degrees (longitude/latitude)", src)
        u = _units_of(ds, d)
        if u and u not in _METRE_UNITS:
            raise InputError(f"{d}.units", ds.coords[d].attrs.get("units"),
                             "metres ('m': a projected grid) or degrees (longitude/latitude)", src)
    return False


def _axis_values(ds, name: str, src: str, what: str) -> np.ndarray:
    if name not in ds.coords:
        raise InputError(f"coordinate {name}", None, f"a 1-D coordinate variable {name} in {what}", src)
    c = ds.coords[name]
    try:
        v = np.asarray(c.values, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"coordinate {name}", str(c.dtype), f"numeric coordinates in {what}", src) from None
    if v.ndim != 1 or v.size < 2:
        raise InputError(f"coordinate {name}", f"shape {v.shape}", "at least 2 cell centres", src)
    if not np.isfinite(v).all():
        raise InputError(f"coordinate {name}", "NaN or infinite values", f"finite coordinates in {what}", src)
    step = np.diff(v)
    if not ((step > 0).all() or (step < 0).all()):
        i = int(np.argmax(np.sign(step) != np.sign(step[0])))
        raise InputError(f"coordinate {name}", f"not monotonic at index {i + 1}",
                         "strictly increasing or decreasing cell centres", src)
    return v


def _monotonic_axis(ds, name: str, src: str) -> tuple[np.ndarray, bool]:
    """Longitude or latitude (degrees) in increasing order, and whether it was decreasing."""
    v = _axis_values(ds, name, src, "degrees")
    flip = bool(v[1] < v[0])
    return (v[::-1] if flip else v), flip


def _regular_axis(ds, name: str, src: str) -> tuple[np.ndarray, bool, float]:
    """Coordinate ``name`` (m) snapped to a regular grid in increasing order, whether it was
    decreasing, and the largest deviation from that grid as a fraction of the spacing."""
    v = _axis_values(ds, name, src, "m")
    flip = bool(v[1] < v[0])
    if flip:
        v = v[::-1]
    n = v.size
    spacing = (v[-1] - v[0]) / (n - 1)
    regular = v[0] + spacing * np.arange(n)  # through the first and last centre
    worst = float(np.max(np.abs(v - regular)) / spacing)
    if worst > SNAP_TOLERANCE:
        step = np.diff(v)
        raise InputError(f"coordinate {name}",
                         f"irregular spacing ({step.min():g} .. {step.max():g} m; a centre is "
                         f"{worst:.3g} of the {spacing:g} m spacing off a regular grid)",
                         f"a regular grid (centres within {SNAP_TOLERANCE:g} of the spacing of "
                         "constant steps, which are snapped)", src)
    return regular, flip, worst


def _grid_mapping_crs(ds, da, src: str):
    """The CRS of ``da``'s CF grid mapping (or a ``crs_wkt``/``spatial_ref`` attribute), or None."""
    name = da.attrs.get("grid_mapping") or da.encoding.get("grid_mapping")
    attrs = None
    if name and str(name).split(":")[0].strip() in ds.variables:
        attrs = dict(ds[str(name).split(":")[0].strip()].attrs)
    elif "crs" in ds.variables and ds["crs"].ndim == 0:
        attrs = dict(ds["crs"].attrs)
    elif "spatial_ref" in ds.variables:
        attrs = dict(ds["spatial_ref"].attrs)
    if not attrs:
        return None, None
    from pyproj import CRS

    origin = None
    if "nbtrack_x_origin" in attrs and "nbtrack_y_origin" in attrs:
        origin = (float(attrs.pop("nbtrack_x_origin")), float(attrs.pop("nbtrack_y_origin")))
    try:
        if "crs_wkt" in attrs or "spatial_ref" in attrs:
            return CRS.from_wkt(attrs.get("crs_wkt") or attrs["spatial_ref"]), origin
        return CRS.from_cf(attrs), origin
    except Exception as exc:  # pyproj raises several types
        raise InputError("grid_mapping", name or "crs", f"a CF grid mapping pyproj can read ({exc}); "
                         "or give crs=...", src) from None


def _metric_georef(crs, src: str) -> GeoRef:
    if crs.is_geographic:
        raise InputError("crs", crs.name, "a projected CRS in metres (the coordinates are metres)", src)
    if not is_metric(crs):
        raise InputError("crs", crs.name, "a projected CRS in metres", src)
    return GeoRef(crs.to_wkt(), 0.0, 0.0, f"{crs.name}")


def _check_values(values: np.ndarray, src: str) -> None:
    """NaN/negative checks before any resampling (the Field repeats them)."""
    bad = ~np.isfinite(values)
    if bad.any():
        iy, ix = np.argwhere(bad)[0]
        raise InputError("values", f"{int(bad.sum())} NaN/infinite cells (first at iy={iy}, ix={ix})",
                         "finite concentrations in kg m-3", src)
    if (values < 0).any():
        raise InputError("values", f"{int((values < 0).sum())} negative cells (min {values.min():.3g})",
                         "concentrations >= 0 kg m-3", src)


def _description(da, ds, src: str) -> str:
    """Human description of a field read from ``src``."""
    text = (ds.attrs.get("description") or da.attrs.get("long_name") or ds.attrs.get("title")
            or str(da.name))
    return f"{text} (from {src})"


def _write_netcdf(field: Field, path: Path) -> None:
    """CF-style NetCDF4 file, float64, lossless.

    A georeferenced field gets a CF grid mapping ``crs`` (pyproj's ``to_cf``, with
    ``crs_wkt``) and x/y in that CRS (the field's metres plus the false origin, so GIS
    tools place it); ``nbtrack_x_origin``/``nbtrack_y_origin`` let :func:`read_field`
    restore the metres from the corner.
    """
    ds = cf_dataset(field.grid, {"concentration": (field.values, {
        "units": Field.units, "long_name": "ground-level mass concentration",
        "standard_name": "mass_concentration_in_air"})}, field.georef,
        {"title": "nbtrack concentration field", "description": field.description})
    encoding = {"concentration": {"zlib": True, "complevel": 4, "_FillValue": None},
                "x": {"_FillValue": None}, "y": {"_FillValue": None}}
    ds.to_netcdf(path, engine="netcdf4", encoding=encoding)


def cf_dataset(grid: Grid, variables: dict, georef: GeoRef | None = None, attrs: dict | None = None):
    """A CF-1.8 ``xarray.Dataset`` of ``variables`` (name -> (values (ny, nx), attrs)) on ``grid``.

    With a ``georef`` the x/y coordinates are in its CRS (the grid's metres plus the false origin)
    and a grid mapping ``crs`` (pyproj's ``to_cf``; ``nbtrack_x_origin``/``nbtrack_y_origin`` give
    the origin back) is attached to every variable, so GIS tools place the data.
    """
    import xarray as xr

    coords, crs = _cf_coords(grid, georef)
    ds = xr.Dataset(
        {name: (("y", "x"), values, dict(a)) for name, (values, a) in variables.items()},
        coords={name: (name, values, a) for name, (values, a) in coords.items()},
        attrs={"Conventions": "CF-1.8", "source": "nbtrack", **(attrs or {})},
    )
    if crs is not None:
        ds["crs"] = ((), np.int32(0), crs)
        for name in variables:
            ds[name].attrs["grid_mapping"] = "crs"
    return ds


def _cf_coords(grid: Grid, georef: GeoRef | None) -> tuple[dict, dict | None]:
    """The CF x/y coordinates of ``grid`` (name -> (values, attrs)) and the grid mapping's
    attributes (None without a ``georef``), as :func:`cf_dataset` and :func:`write_cf_netcdf` write them."""
    xo, yo = (0.0, 0.0) if georef is None else (georef.x_origin, georef.y_origin)
    coords = {
        "x": (grid.x + xo, {"units": "m", "axis": "X", "standard_name": "projection_x_coordinate",
                            "long_name": "x of cell centre"}),
        "y": (grid.y + yo, {"units": "m", "axis": "Y", "standard_name": "projection_y_coordinate",
                            "long_name": "y of cell centre"}),
    }
    crs = None if georef is None else {**georef.crs.to_cf(), "nbtrack_x_origin": xo, "nbtrack_y_origin": yo}
    return coords, crs


def write_cf_netcdf(path: Path, grid: Grid, variables: dict, georef: GeoRef | None = None,
                    dtype: str = "f4", complevel: int = 4) -> None:
    """Write ``variables`` (name -> (values (ny, nx), attrs)) on ``grid`` as a CF-1.8 NetCDF4 file
    with netCDF4 directly: the file ``cf_dataset(...).to_netcdf(path, encoding={name: {"dtype":
    "float32", "zlib": True, "complevel": 4}})`` writes (the same variables, attributes, fill values
    and compression), without importing xarray."""
    import netCDF4

    coords, crs = _cf_coords(grid, georef)
    with netCDF4.Dataset(path, "w", format="NETCDF4") as nc:
        nc.setncatts({"Conventions": "CF-1.8", "source": "nbtrack"})
        nc.createDimension("y", grid.ny)
        nc.createDimension("x", grid.nx)
        for name, (values, a) in variables.items():
            v = nc.createVariable(name, dtype, ("y", "x"), zlib=True, complevel=complevel,
                                  fill_value=np.array(np.nan, dtype=dtype))
            v.setncatts({**a, **({"grid_mapping": "crs"} if crs is not None else {})})
            v[...] = np.asarray(values).astype(dtype)
        for name, (values, a) in coords.items():
            v = nc.createVariable(name, "f8", (name,), fill_value=np.nan)
            v.setncatts(a)
            v[...] = values
        if crs is not None:
            v = nc.createVariable("crs", "i4", ())
            v.setncatts(crs)
            v.assignValue(0)


# --- GeoTIFF -----------------------------------------------------------------------
def _rasterio(src: str):
    """The rasterio module, or an InputError saying how to install it."""
    try:
        import rasterio
    except ImportError:
        raise InputError("file", src, "a NetCDF file, or install GeoTIFF support: "
                         "pip install 'nbtrack[geotiff]' (rasterio)") from None
    return rasterio


def _read_geotiff(path: Path, *, height=None, cell=None, crs=None, units=None, molar_mass=None,
                  temperature=None, pressure=None) -> Field:
    """Read band 1 of a north-up GeoTIFF (metres, or a geographic CRS) with a units tag."""
    src = str(path)
    rasterio = _rasterio(src)
    notes: list[str] = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", rasterio.errors.NotGeoreferencedWarning)  # checked below
            with rasterio.open(path) as ds:
                t, file_crs, nodata, count = ds.transform, ds.crs, ds.nodata, ds.count
                file_units = ds.tags(1).get("units") or ds.tags().get("units") or (ds.units[0] or None)
                values = ds.read(1).astype(np.float64)
                description = ds.tags().get("description") or ds.descriptions[0] or path.name
    except rasterio.errors.RasterioError as exc:
        raise InputError("file", src, f"a readable GeoTIFF ({exc})") from None
    if count > 1:
        notes.append(f"read band 1 of {count}")
    if height is not None:
        notes.append(f"height={height:g} ignored: a GeoTIFF band is one level")
    if t.is_identity and file_crs is None:
        raise InputError("transform", "none (not georeferenced)",
                         "a georeferenced GeoTIFF (geotransform in metres)", src)
    if t.b != 0 or t.d != 0:
        raise InputError("transform", tuple(t)[:6], "a north-up grid without rotation", src)
    file_crs = None if file_crs is None else parse_crs(file_crs.to_wkt(), src)
    crs_obj, crs_note = choose_crs(crs, file_crs, src)
    geographic = crs_obj is not None and crs_obj.is_geographic
    if not geographic:
        if not np.isclose(abs(t.a), abs(t.e), rtol=1e-5, atol=0.0):
            raise InputError("pixel size", (t.a, t.e), "square pixels", src)
        if crs_obj is not None and not is_metric(crs_obj):
            raise InputError("crs", crs_obj.name, "a projected CRS in metres, a geographic CRS "
                             "(longitude/latitude), or none", src)
    if nodata is not None:
        hole = np.isnan(values) if np.isnan(nodata) else values == nodata
        if hole.any():
            raise InputError("values", f"{int(hole.sum())} nodata cells", "a value in every cell", src)
    values = convert_noted(values, file_units, src, notes, units=units, molar_mass=molar_mass,
                      temperature=temperature, pressure=pressure)
    _check_values(values, src)
    georef = None
    if geographic:
        ny, nx = values.shape
        lon = t.c + t.a * (np.arange(nx) + 0.5)
        lat = t.f + t.e * (np.arange(ny) + 0.5)
        if lon[1] < lon[0]:
            lon, values = lon[::-1], values[:, ::-1]
        if lat[1] < lat[0]:
            lat, values = lat[::-1], values[::-1, :]
        grid, values, georef, more = resample_geographic(lon, lat, values, cell=cell,
                                                         geographic_crs=crs_obj, source=src)
        notes.extend(more)
    else:
        values, grid = _north_up_to_grid(values, t)
        if crs_obj is not None:
            georef = _metric_georef(crs_obj, src)
        if cell is not None:
            notes.append(f"cell={cell:g} ignored: the file is already a regular metre grid of {grid.dx:g} m")
    if crs_note:
        notes.append(crs_note)
    return _field(grid, values, f"{description} (from {src})", src, georef=georef, notes=notes)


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


def _field(grid: Grid, values: np.ndarray, description: str, src: str, *, georef=None,
           notes=()) -> Field:
    """A Field, with the file named in any validation error and the notes in its description."""
    notes = tuple(notes)
    if notes:
        description = description[:-1] + "; " + "; ".join(notes) + ")" if description.endswith(")") \
            else description + " (" + "; ".join(notes) + ")"
    try:
        return Field(grid, values, description, georef=georef, notes=notes)
    except InputError as exc:
        raise InputError(exc.field, exc.value, exc.allowed, src) from None
