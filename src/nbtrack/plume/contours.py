"""Contours out for a map: super-level sets of a field as GeoJSON (RFC 7946) (polygons).

For each level l the region {c >= l} of a log10 field on a :class:`~nbtrack.grid.Grid` is
traced with contourpy's filled contours (between the cell centres, linear interpolation)
and assembled into shapely (Multi)Polygons with holes; no polygon code is written here.

With a :class:`~nbtrack.plume.geo.GeoRef` the polygons are mapped to WGS84 longitude/latitude
(RFC 7946: exterior rings counter-clockwise, holes clockwise); without one they stay in the
field's metres, and the CRS is named where known (a ``"crs"`` member, as QGIS/GDAL read it,
and a ``crs`` property), else ``"local metres"``.

    write_contours("contours.geojson", log10_values, grid, levels, georef=field.georef)
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..grid import Grid


def superlevel_geometry(log10_values, grid: Grid, level: float):
    """The region ``log10_values >= log10(level)`` (``level`` in kg m-3) as a shapely MultiPolygon, in m.

    Traced by contourpy between the cell centres (so a region touching the border is cut
    at the outermost centres). Empty if the field never reaches the level.
    """
    import contourpy
    import shapely
    from shapely.geometry import MultiPolygon, Polygon
    from shapely.geometry.polygon import orient

    z = np.asarray(log10_values, dtype=float)
    if z.shape != grid.shape:
        raise InputError("log10_values.shape", z.shape, f"the grid's shape {grid.shape}")
    if not (np.isfinite(level) and level > 0):
        raise InputError("level", level, "a concentration > 0 kg m-3")
    lo = float(np.log10(level))
    top = float(np.nanmax(z)) if np.isfinite(z).any() else -np.inf
    if not top >= lo:
        return MultiPolygon()
    gen = contourpy.contour_generator(grid.x, grid.y, z, fill_type=contourpy.FillType.OuterOffset)
    points, offsets = gen.filled(lo, max(top, lo) + 1.0)
    polys = []
    for pts, offs in zip(points, offsets):
        rings = [pts[offs[k]:offs[k + 1]] for k in range(len(offs) - 1)]
        rings = [r for r in rings if len(r) >= 4]
        if rings:
            poly = Polygon(rings[0], rings[1:])
            if not poly.is_valid:
                poly = shapely.make_valid(poly)
            polys.extend(_polygons(poly))
    polys = [orient(p, sign=1.0) for p in polys if not p.is_empty and p.area > 0]
    return MultiPolygon(polys)


def _polygons(geom):
    """The Polygons of any shapely geometry."""
    if geom.geom_type == "Polygon":
        return [geom]
    return [p for g in getattr(geom, "geoms", []) for p in _polygons(g)]


def contours_geojson(log10_values, grid: Grid, levels, *, georef=None, crs=None,
                     lonlat: bool | None = None, properties: dict | None = None) -> dict:
    """A GeoJSON FeatureCollection (dict): one Feature per level with its super-level set.

    Parameters
    ----------
    log10_values:
        log10 concentration (log10 kg m-3) on ``grid``, shape ``grid.shape``.
    levels:
        Concentration levels, kg m-3.
    georef:
        The field's :class:`~nbtrack.plume.geo.GeoRef`; with it the polygons are in WGS84
        longitude/latitude (RFC 7946), unless ``lonlat=False``.
    crs:
        Name of the metres' CRS where there is no georef (e.g. ``"EPSG:32632"``).
    properties:
        Extra properties for every Feature (e.g. the run's name).

    Each Feature's geometry is a MultiPolygon (with holes where the region has them);
    its properties: ``level_kg_m3``, ``level_log10``, ``area_m2`` (in the field's metres),
    ``polygons``, ``crs``, and ``properties``.
    """
    import shapely
    from shapely.geometry import mapping
    from shapely.geometry.polygon import orient

    if lonlat is None:
        lonlat = georef is not None
    if lonlat and georef is None:
        raise InputError("lonlat", True, "a georef to map the field's metres to longitude/latitude")
    if lonlat:
        crs_name = "EPSG:4326 (WGS84 longitude/latitude)"

        def to_out(xy):
            lon, lat = georef.to_lonlat(xy[:, 0], xy[:, 1])
            return np.round(np.column_stack([lon, lat]), 8)
    else:
        crs_name = (georef.name if georef is not None and crs is None else crs) or "local metres (CRS unknown)"

        def to_out(xy):
            if georef is not None:
                xy = xy + np.array([georef.x_origin, georef.y_origin])
            return np.round(xy, 3)
    features = []
    for level in levels:
        geom = superlevel_geometry(log10_values, grid, float(level))
        out = shapely.transform(geom, to_out)
        out = shapely.geometry.MultiPolygon([orient(p, sign=1.0) for p in _polygons(out)])
        features.append({
            "type": "Feature",
            "geometry": mapping(out),
            "properties": {"level_kg_m3": float(level), "level_log10": float(np.log10(level)),
                           "area_m2": float(geom.area), "polygons": len(geom.geoms), "crs": crs_name,
                           **(properties or {})},
        })
    collection = {"type": "FeatureCollection", "features": features}
    if not lonlat and crs_name and not crs_name.startswith("local"):
        collection["crs"] = {"type": "name", "properties": {"name": crs_name}}
    return collection


def write_contours(path, log10_values, grid: Grid, levels, *, georef=None, crs=None,
                   lonlat: bool | None = None, properties: dict | None = None) -> Path:
    """Write :func:`contours_geojson` to ``path`` (``.geojson``); returns the path."""
    path = Path(path)
    if not path.parent.is_dir():
        raise InputError("path", str(path), "a file in an existing folder")
    doc = contours_geojson(log10_values, grid, levels, georef=georef, crs=crs, lonlat=lonlat,
                           properties=properties)
    try:
        path.write_text(json.dumps(_lists(doc)) + "\n")
    except OSError as exc:
        raise InputError("path", str(path), f"a writable file ({exc})") from None
    return path


def write_field_contours(field, path, levels, **kwargs) -> Path:
    """The true contours of a :class:`~nbtrack.plume.Field` (its georef decides lon/lat or metres)."""
    return write_contours(path, field.log10(), field.grid, levels, georef=field.georef, **kwargs)


def _lists(obj):
    """Tuples (shapely's mapping) to lists, for compact JSON."""
    if isinstance(obj, dict):
        return {k: _lists(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_lists(v) for v in obj]
    return obj
