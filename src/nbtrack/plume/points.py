"""Receptor tables (x, y, concentration) gridded to a Field: CSV/whitespace tables and AERMOD PLOTFILEs.

A table is one receptor per row. Columns are found by their header (``x``/``easting``,
``y``/``northing`` or ``lon``/``lat``, and ``concentration``/``conc``/``c``/``value`` -- or
``column=``), the units from a bracketed header suffix (``conc [ug/m3]``), a comment line
``# units: ug/m3`` or ``units=``. Comment lines start with ``#`` or ``*``.

AERMOD's PLOTFILE is recognised by its ``*`` header (``* AERMOD ...``, ``PLOT FILE OF``):
the first three columns are X, Y and the concentration (``AVERAGE CONC``, or the high
value), in µg/m³ (AERMOD's default CONC unit) unless ``units=`` says otherwise; the
coordinates are usually UTM, given by ``crs="EPSG:326nn"``.

The receptors are gridded like the reconstruction (SPEC decision 11,
:func:`nbtrack.metrics.reconstruct`): linear interpolation over their Delaunay triangulation
in log10 space (scipy's LinearNDInterpolator); cells outside the receptors' convex hull are 0.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import Grid
from .units import convert_noted
from .geo import LOG_INTERP_FLOOR, GeoRef, choose_crs, is_metric, local_projection, parse_crs

#: The grid made from a table has at most this many cells (the cell is enlarged to fit).
MAX_CELLS = 4_000_000

_X_NAMES = {"x", "easting", "east", "utm_x", "utmx", "x_m", "xr", "xcoord", "x_utm"}
_Y_NAMES = {"y", "northing", "north", "utm_y", "utmy", "y_m", "yr", "ycoord", "y_utm"}
_LON_NAMES = {"lon", "longitude", "long", "lng"}
_LAT_NAMES = {"lat", "latitude"}
_C_NAMES = {"c", "conc", "concentration", "value", "average conc", "average_conc", "avg conc",
            "mass_concentration", "concentration_kg_m3"}
_UNITS_SUFFIX = re.compile(r"^(.*?)\s*[\[(]\s*([^\])]+?)\s*[\])]\s*$")
_UNITS_COMMENT = re.compile(r"^[#*]\s*units?\s*[:=]\s*(.+?)\s*$", re.IGNORECASE)


def read_table(path, *, column: str | None = None, units: str | None = None, crs=None,
               cell: float | None = None, molar_mass: float | None = None,
               temperature: float | None = None, pressure: float | None = None):
    """Read a receptor table and grid it to a :class:`Field` (see the module docstring).

    Parameters
    ----------
    column:
        Name of the concentration column (default: the one the header calls concentration).
    units:
        Concentration units (default: from the header; µg/m³ for an AERMOD PLOTFILE).
    crs:
        CRS of the coordinates (e.g. ``"EPSG:32632"``); projected metres are kept as they
        are, a geographic CRS (or lon/lat columns) is projected to a local
        azimuthal-equidistant grid with its origin at the lower-left corner.
    cell:
        Cell size (m); default the receptors' median nearest-neighbour spacing.
    """
    from .field import Field

    path = Path(path)
    src = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        text = path.read_text(encoding="latin-1")
    except OSError as exc:
        raise InputError("file", src, f"a readable table ({exc})") from None
    notes: list[str] = []
    table = _parse(text, column, src)
    x, y, c = table["x"], table["y"], table["c"]
    if table["aermod"]:
        notes.append("AERMOD PLOTFILE: columns X, Y and " + repr(table["c_name"]))
    else:
        notes.append(f"table columns {table['x_name']!r}, {table['y_name']!r}, {table['c_name']!r}")
    file_units = table["units"]
    if file_units is None and table["aermod"] and units is None:
        file_units = "ug/m3"
        notes.append("units ug/m3 assumed (AERMOD's CONC unit; give units= if the run used EMISUNIT)")
    c = convert_noted(c, file_units, src, notes, units=units, molar_mass=molar_mass,
                 temperature=temperature, pressure=pressure)
    if not np.isfinite(c).all():
        raise InputError("concentration", f"{int((~np.isfinite(c)).sum())} non-finite values",
                         "finite concentrations", src)
    if (c < 0).any():
        raise InputError("concentration", f"{int((c < 0).sum())} negative values (min {c.min():.3g})",
                         "concentrations >= 0", src)
    x, y, c = _one_per_receptor(x, y, c, table, src, notes)

    crs_obj, crs_note = choose_crs(crs, None, src)
    if table["geographic"] and crs_obj is None:
        crs_obj = parse_crs("EPSG:4326")
        crs_note = "longitude/latitude columns taken as WGS84 (EPSG:4326)"
    if crs_note:
        notes.append(crs_note)
    georef = None
    if crs_obj is not None and crs_obj.is_geographic:
        from pyproj import Transformer

        lon_c, lat_c = (x.min() + x.max()) / 2, (y.min() + y.max()) / 2
        local = local_projection(lon_c, lat_c)
        px, py = Transformer.from_crs(crs_obj, local, always_xy=True).transform(x, y)
        x0, y0 = float(np.min(px)), float(np.min(py))
        x, y = np.asarray(px) - x0, np.asarray(py) - y0
        georef = GeoRef(local.to_wkt(), x0, y0, f"receptors in {crs_obj.name}, projected")
        notes.append(f"projected the receptors with pyproj to an azimuthal-equidistant projection "
                     f"(WGS84) centred on latitude {lat_c:.6f}, longitude {lon_c:.6f}; origin (0, 0) = "
                     "the lower-left receptor corner")
    elif crs_obj is not None:
        if not is_metric(crs_obj):
            raise InputError("crs", crs_obj.name, "a projected CRS in metres or a geographic CRS", src)
        georef = GeoRef(crs_obj.to_wkt(), 0.0, 0.0, crs_obj.name)
    grid, values, more = grid_points(x, y, c, cell=cell, source=src)
    notes.extend(more)
    description = f"receptor table {path.name} (from {src}; " + "; ".join(notes) + ")"
    try:
        return Field(grid, values, description, georef=georef, notes=tuple(notes))
    except InputError as exc:
        raise InputError(exc.field, exc.value, exc.allowed, src) from None


def grid_points(x, y, c, *, cell: float | None = None, source: str | None = None
                ) -> tuple[Grid, np.ndarray, list[str]]:
    """Grid concentrations ``c`` (kg m-3) at points ``(x, y)`` (m) by log-linear Delaunay interpolation.

    The grid's cell centres start at the smallest x and y and cover the points' bounding
    box; its cell is ``cell`` or the median nearest-neighbour distance of the points
    (enlarged where the grid would exceed :data:`MAX_CELLS`). Values are interpolated
    linearly in log10 space over the Delaunay triangulation (values at or below
    :data:`~nbtrack.plume.geo.LOG_INTERP_FLOOR` count as zero); cells outside the points'
    convex hull are 0. Returns the grid, the values and a note.
    """
    from scipy.interpolate import LinearNDInterpolator
    from scipy.spatial import QhullError, cKDTree

    pts = np.column_stack([np.asarray(x, dtype=float), np.asarray(y, dtype=float)])
    c = np.asarray(c, dtype=float)
    if len(pts) < 3:
        raise InputError("receptors", len(pts), "at least 3 receptors (not on one line)", source)
    notes = []
    if cell is None:
        d, _ = cKDTree(pts).query(pts, k=2)
        cell = float(np.median(d[:, 1]))
        how = "the receptors' median spacing"
    else:
        how = "as asked"
        if not (np.isfinite(cell) and cell > 0):
            raise InputError("cell", cell, "a cell size > 0 m", source)
    w, h = float(np.ptp(pts[:, 0])), float(np.ptp(pts[:, 1]))
    if not (w > 0 and h > 0):
        raise InputError("receptors", f"{w:g} m x {h:g} m", "receptors spread over an area", source)
    n = (np.floor(w / cell + 1e-6) + 1) * (np.floor(h / cell + 1e-6) + 1)
    if n > MAX_CELLS:
        cell = float(np.sqrt(w * h / MAX_CELLS)) * 1.0001
        how += f", enlarged to keep the grid at most {MAX_CELLS:,} cells"
    nx, ny = int(np.floor(w / cell + 1e-6)) + 1, int(np.floor(h / cell + 1e-6)) + 1
    if nx < 2 or ny < 2:
        raise InputError("cell", cell, f"a cell size that fits at least 2 x 2 cells into the "
                         f"receptors' {w:.0f} m x {h:.0f} m", source)
    grid = Grid(float(pts[:, 0].min()), float(pts[:, 1].min()), float(cell), nx, ny)
    logc = np.log10(np.maximum(c, LOG_INTERP_FLOOR))
    try:
        interp = LinearNDInterpolator(pts, logc, fill_value=np.nan)
    except QhullError:
        raise InputError("receptors", "all on one line", "receptors spread over an area", source) from None
    xx, yy = np.meshgrid(grid.x, grid.y)
    out_log = interp(xx, yy)
    outside = np.isnan(out_log)
    values = np.where(outside | (out_log <= np.log10(LOG_INTERP_FLOOR) + 1e-9), 0.0,
                      10.0 ** np.nan_to_num(out_log, nan=-300.0))
    notes.append(f"gridded {len(pts)} receptors by log-linear interpolation over their Delaunay "
                 f"triangulation to {nx} x {ny} cells of {cell:.4g} m ({how}); "
                 f"{int(outside.sum())} cells outside the receptors' convex hull set to 0")
    return grid, values, notes


# --- parsing ---------------------------------------------------------------------------
def _parse(text: str, column: str | None, src: str) -> dict:
    """Columns x, y, c of a table, its header names, units and kind."""
    lines = text.splitlines()
    comments, data = [], []
    for i, line in enumerate(lines):
        s = line.strip()
        if not s:
            continue
        (comments if s[0] in "#*" and not data else data).append((i + 1, s))
    aermod = any(s.startswith("*") and re.search(r"AERMOD|PLOT\s*FILE", s, re.IGNORECASE)
                 for _, s in comments)
    file_units = None
    for _, s in comments:
        m = _UNITS_COMMENT.match(s)
        if m:
            file_units = m.group(1)
    data = [(i, s) for i, s in data if s[0] not in "#*"]
    if not data:
        raise InputError("file", src, "a receptor table with x, y, concentration rows "
                         "(or a .nc/.tif raster)")
    delim = "," if "," in data[0][1] else ";" if ";" in data[0][1] else "\t" if "\t" in data[0][1] else None

    def split(s: str) -> list[str]:
        return [t.strip() for t in (s.split(delim) if delim else s.split())]

    header = None
    if not aermod and not _numeric(split(data[0][1])):
        header = split(data[0][1])
        data = data[1:]
    elif aermod:
        names = [s.lstrip("*").strip() for _, s in comments if not set(s.lstrip("*").strip()) <= set("_- ")]
        cands = [re.split(r"\s{2,}", n) for n in names if re.match(r"^X\s+Y\b", n, re.IGNORECASE)]
        header = cands[-1] if cands else None
    if aermod:
        xi, yi, ci = 0, 1, 2
        c_name = header[2] if header and len(header) > 2 else "column 3"
        if column is not None:
            ci = _find(header, {column.lower()}, column, src, required=True)
            c_name = column
        x_name, y_name, geographic = "X", "Y", False
    else:
        if header is None:
            if column is not None:
                raise InputError("column", column, "a table with a header naming its columns", src)
            xi, yi, ci = 0, 1, 2
            x_name, y_name, c_name, geographic = "column 1", "column 2", "column 3", False
        else:
            names, suffix_units = [], {}
            for k, hname in enumerate(header):
                m = _UNITS_SUFFIX.match(hname)
                names.append((m.group(1) if m else hname).strip().lower())
                if m:
                    suffix_units[k] = m.group(2)
            xi = _find(names, _X_NAMES, None, src)
            yi = _find(names, _Y_NAMES, None, src)
            geographic = False
            if xi is None or yi is None:
                xi, yi = _find(names, _LON_NAMES, None, src), _find(names, _LAT_NAMES, None, src)
                geographic = True
            if xi is None or yi is None:
                raise InputError("columns", header, "columns x and y (or easting/northing, or lon and lat)", src)
            if column is not None:
                ci = _find(names, {column.lower()}, column, src, required=True)
            else:
                ci = _find(names, _C_NAMES, None, src)
                if ci is None:
                    conc = [k for k, nm in enumerate(names) if "conc" in nm]
                    ci = conc[0] if len(conc) == 1 else None
                if ci is None:
                    raise InputError("columns", header, "a concentration column (concentration, "
                                     "conc, c or value), or column='NAME'", src)
            x_name, y_name, c_name = header[xi], header[yi], header[ci]
            if ci in suffix_units:
                file_units = suffix_units[ci]
    need = max(xi, yi, ci) + 1
    rows = [split(s) for _, s in data]
    for (i, line), r in zip(data, rows):
        if len(r) < need:
            raise InputError(f"line {i}", line, f"a row of at least {need} columns (x, y, "
                             "concentration; or a .nc/.tif raster)", src)
    try:
        xyz = np.array([(r[xi], r[yi], r[ci]) for r in rows])
        xyz = np.char.replace(xyz, "D", "E").astype(float)  # Fortran exponents
    except ValueError as exc:
        i, line = next(d for d, r in zip(data, rows) if not _numeric([r[xi], r[yi], r[ci]]))
        raise InputError(f"line {i}", line, f"numbers in the x, y and concentration columns ({exc})",
                         src) from None
    extra = {}
    if aermod:
        for name, k in (("AVE", 6), ("GRP", 7)):
            extra[name] = [r[k] if len(r) > k else "" for r in rows]
    return dict(x=xyz[:, 0], y=xyz[:, 1], c=xyz[:, 2], x_name=x_name, y_name=y_name, c_name=c_name,
                units=file_units, aermod=aermod, geographic=geographic, extra=extra)


def _numeric(tokens: list[str]) -> bool:
    try:
        [float(t.replace("D", "E")) for t in tokens]
    except ValueError:
        return False
    return bool(tokens)


def _find(names, wanted: set[str], label, src: str, required: bool = False):
    """Index of the one column whose (lower-case) name is in ``wanted``."""
    if names is None:
        raise InputError("column", label, "a table with a header naming its columns", src)
    hits = [k for k, n in enumerate(names) if n.strip().lower() in wanted]
    if len(hits) == 1:
        return hits[0]
    if required or len(hits) > 1:
        raise InputError("column", label if label else sorted(wanted), f"one of the columns {list(names)}", src)
    return None


def _one_per_receptor(x, y, c, table, src: str, notes: list[str]):
    """Drop exact duplicate rows; refuse a receptor with several different values."""
    pts, first, inverse, counts = np.unique(np.column_stack([x, y]), axis=0, return_index=True,
                                            return_inverse=True, return_counts=True)
    if len(pts) == len(x):
        return x, y, c
    inverse = inverse.ravel()
    lo = np.full(len(pts), np.inf)
    hi = np.full(len(pts), -np.inf)
    np.minimum.at(lo, inverse, c)
    np.maximum.at(hi, inverse, c)
    if np.any(hi > lo):
        groups = {k: sorted(set(v)) for k, v in table["extra"].items() if len(set(v)) > 1}
        hint = f" (the table mixes {groups})" if groups else ""
        raise InputError("receptors", f"{int(np.sum(hi > lo))} receptors with several different values{hint}",
                         "one value per receptor: keep one source group / averaging period", src)
    notes.append(f"{len(x) - len(pts)} duplicate rows dropped")
    return pts[:, 0], pts[:, 1], c[first]
