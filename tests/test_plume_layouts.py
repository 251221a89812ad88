"""Real plume layouts (issue 15): tolerant grids, variable choice, extra dimensions, lat/lon grids,
receptor tables (AERMOD PLOTFILE), EPSG:4326 GeoTIFF, ppm, and GeoJSON contours back out.

Fixtures are built in tmp_path, small and seeded.
"""

import json

import numpy as np
import pytest
import xarray as xr
from pyproj import CRS, Transformer

from nbtrack.cli import main
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import (PAPER_LEVELS, Field, GaussianPlume, GeoRef, read_field, superlevel_geometry,
                           write_field_contours)
from nbtrack.plume.units import P_DEFAULT, R, T_DEFAULT

GRID = Grid(x0=1005.0, y0=-495.0, dx=10.0, nx=7, ny=5)
#: The "model's own" metric frame: transverse Mercator at 49.9 N, (5000, 5000) m = its centre.
LAT0, LON0 = 49.9, 8.65
GEN = CRS.from_proj4(f"+proj=tmerc +lat_0={LAT0} +lon_0={LON0} +k=1 +x_0=5000 +y_0=5000 "
                     "+datum=WGS84 +units=m +no_defs")
PLUME = GaussianPlume()  # the default plume's parameters, on the 10 km x 10 km area


def blob(grid=GRID):
    xx, yy = np.meshgrid(grid.x, grid.y)
    return 1e-6 * np.exp(-((xx - 1030) ** 2 + (yy + 470) ** 2) / 800.0)


def metric_ds(values=None, x=None, y=None, **vars_):
    values = blob() if values is None else values
    data = {"concentration": (("y", "x"), values, {"units": "kg m-3"})} if not vars_ else vars_
    return xr.Dataset(data, coords={"x": ("x", GRID.x if x is None else x, {"units": "m"}),
                                    "y": ("y", GRID.y if y is None else y, {"units": "m"})})


def write(tmp_path, ds, name="f.nc"):
    path = tmp_path / name
    ds.to_netcdf(path)
    return path


def latlon_plume(dlat=0.00018, dlon=0.00028, half_lat=0.0468, half_lon=0.0728, plume=PLUME):
    """The default plume sampled at the nodes of a lat/lon grid around (49.9 N, 8.65 E), kg m-3.

    The lat/lon grid's metric footprint (through GEN) covers about 10.4 km x 10.4 km,
    cells about 20 m; returns lon, lat (1-D, increasing) and values[lat, lon].
    """
    lat = np.arange(LAT0 - half_lat, LAT0 + half_lat + 1e-12, dlat)
    lon = np.arange(LON0 - half_lon, LON0 + half_lon + 1e-12, dlon)
    lo, la = np.meshgrid(lon, lat)
    x, y = Transformer.from_crs("EPSG:4326", GEN, always_xy=True).transform(lo, la)
    return lon, lat, plume.concentration(x, y)


def hysplit_ds(lon, lat, values, units="kg m-3", levels=(100.0,), times=(0.0,)):
    """The layout of HYSPLIT's con2cdf4: (time, levels, latitude, longitude)."""
    v = np.broadcast_to(values, (len(times), len(levels)) + values.shape).copy()
    return xr.Dataset(
        {"TEST": (("time", "levels", "latitude", "longitude"), v, {"units": units})},
        coords={"time": ("time", np.asarray(times), {"units": "hours since 2024-01-01 00:00"}),
                "levels": ("levels", np.asarray(levels), {"units": "m"}),
                "latitude": ("latitude", lat, {"units": "degrees_north"}),
                "longitude": ("longitude", lon, {"units": "degrees_east"})})


# --- 1. tolerant regular grids ---------------------------------------------------------------
def test_rounded_decimal_coordinates_are_snapped(tmp_path):
    rng = np.random.default_rng(1)
    x = GRID.x + rng.uniform(-1, 1, GRID.nx) * 1e-4 * GRID.dx  # rounded decimals: 1e-4 of a cell
    y = GRID.y + rng.uniform(-1, 1, GRID.ny) * 1e-4 * GRID.dx
    f = read_field(write(tmp_path, metric_ds(x=x, y=y)))
    assert f.grid.dx == pytest.approx(10.0, rel=1e-4) and f.grid.shape == GRID.shape
    assert f.grid.x0 == pytest.approx(GRID.x0, abs=2e-3)
    assert any("snapped" in n for n in f.notes) and "snapped" in f.description
    np.testing.assert_array_equal(f.values, blob())


def test_coordinates_off_by_more_than_one_percent_are_refused_with_the_figure(tmp_path):
    x = GRID.x.copy()
    x[3] += 0.3  # 3 % of the spacing
    with pytest.raises(InputError) as info:
        read_field(write(tmp_path, metric_ds(x=x)))
    assert "coordinate x" in str(info.value) and "0.03" in str(info.value)


# --- 2. choosing the variable ----------------------------------------------------------------
def test_the_variable_with_concentration_units_is_chosen(tmp_path):
    ds = metric_ds(conc_ug=(("y", "x"), blob() * 1e9, {"units": "ug m-3"}),
                   deposition=(("y", "x"), blob() * 5, {"units": "kg m-2"}))
    f = read_field(write(tmp_path, ds))
    np.testing.assert_allclose(f.values, blob(), rtol=1e-12)
    assert any("'conc_ug' chosen" in n for n in f.notes)


def test_two_concentration_variables_give_one_line_listing_both(tmp_path):
    ds = metric_ds(a=(("y", "x"), blob(), {"units": "kg m-3"}),
                   b=(("y", "x"), blob(), {"units": "mg/m3"}))
    path = write(tmp_path, ds)
    with pytest.raises(InputError) as info:
        read_field(path)
    msg = str(info.value)
    assert "'a'" in msg and "'b'" in msg and "variable=" in msg and "\n" not in msg
    assert read_field(path, variable="b").max == pytest.approx(blob().max() * 1e-6)


def test_values_down_to_1e_34_survive(tmp_path):
    v = blob()
    v[0, :] = 1e-34
    v[1, 0] = 0.0
    f = read_field(write(tmp_path, metric_ds(values=v)))
    assert f.values[0].tolist() == [1e-34] * GRID.nx and f.values[1, 0] == 0.0


# --- 3. extra dimensions -----------------------------------------------------------------------
def test_time_and_levels_of_length_one_are_squeezed(tmp_path):
    ds = metric_ds().expand_dims(time=[0.0], levels=[10.0])
    f = read_field(write(tmp_path, ds))
    np.testing.assert_array_equal(f.values, blob())
    assert any("squeezed" in n and "time" in n and "levels" in n for n in f.notes)


def test_several_heights_need_height_which_interpolates_log_linearly(tmp_path):
    a, b = blob(), blob() ** 0.5 * 1e-3
    stack = np.stack([a, b, b * 0.1])
    ds = xr.Dataset({"c": (("z", "y", "x"), stack, {"units": "kg m-3"})},
                    coords={"z": ("z", [0.0, 20.0, 50.0], {"units": "m"}), "x": GRID.x, "y": GRID.y})
    path = write(tmp_path, ds)
    with pytest.raises(InputError) as info:
        read_field(path)
    assert "0, 20, 50 m" in str(info.value) and "height=" in str(info.value)
    np.testing.assert_allclose(read_field(path, height=20).values, b, rtol=1e-12)
    mid = read_field(path, height=10)  # half way: the geometric mean
    np.testing.assert_allclose(mid.values, np.sqrt(a * b), rtol=1e-10)
    assert any("log-linearly" in n for n in mid.notes)
    with pytest.raises(InputError, match="height"):
        read_field(path, height=80)


def test_several_time_frames_are_a_field_in_time(tmp_path):
    """HYSPLIT's (time, levels, latitude, longitude) with two hourly frames: a FramedField whose frames
    go through the same projection as a steady field (issue 16)."""
    lon, lat, v = latlon_plume(dlat=0.002, dlon=0.003)
    f = read_field(write(tmp_path, hysplit_ds(lon, lat, v, times=(0.0, 1.0))))
    steady = read_field(write(tmp_path, hysplit_ds(lon, lat, v), name="one.nc"))
    assert f.is_dynamic and f.span == (0.0, 3600.0) and f.grid == steady.grid
    np.testing.assert_array_equal(f.frame(1800.0).values, steady.values)
    assert any("2024-01-01 00:00:00" in n for n in f.notes)


# --- 4. geographic grids -----------------------------------------------------------------------
def areas(field):
    return np.array([field.superlevel(level).sum() * field.grid.dx ** 2 for level in PAPER_LEVELS])


def test_latlon_grid_at_49_9_n_keeps_the_area_above_each_level(tmp_path):
    """HYSPLIT layout (time, levels of length 1, latitude, longitude) in ug m-3.

    Measured: +0.04 %, +0.05 %, -0.52 % (1e-7, 1e-6, 1e-5) against the native 20 m metric field.
    """
    lon, lat, v = latlon_plume()
    f = read_field(write(tmp_path, hysplit_ds(lon, lat, v * 1e9, units="ug m-3")))
    native = PLUME.field(Grid.from_extent(0.0, 10000.0, 0.0, 10000.0, 20.0))
    rel = areas(f) / areas(native) - 1.0
    assert np.all(np.abs(rel) <= 0.02), rel
    assert f.georef is not None and "azimuthal-equidistant" in " ".join(f.notes)
    assert f.grid.x0 == f.grid.dx / 2 and f.grid.y0 == f.grid.dx / 2  # origin: lower-left corner
    assert f.grid.dx == pytest.approx(min(0.00028 * 71.74e3, 0.00018 * 111.2e3), rel=0.01)  # native, smaller side
    # the georef puts the plume where it was: points of the model's frame, via lon/lat
    rng = np.random.default_rng(5)
    xg, yg = rng.uniform(500, 9500, 4000), rng.uniform(500, 9500, 4000)
    c = PLUME.concentration(xg, yg)
    keep = (c > 1e-8) & (np.hypot(xg - PLUME.source_x, yg - PLUME.source_y) > 500)
    lo, la = Transformer.from_crs(GEN, "EPSG:4326", always_xy=True).transform(xg[keep], yg[keep])
    mine = f.at(*f.georef.from_lonlat(lo, la))
    assert np.median(np.abs(np.log10(mine / c[keep]))) < 0.01


def test_georef_round_trip_and_cell_option(tmp_path):
    lon, lat, v = latlon_plume(dlat=0.001, dlon=0.0015)
    f = read_field(write(tmp_path, hysplit_ds(lon, lat, v)), cell=250.0)
    assert f.grid.dx == 250.0
    x, y = np.array([0.0, 1234.5]), np.array([0.0, 777.0])
    lo, la = f.georef.to_lonlat(x, y)
    back = f.georef.from_lonlat(lo, la)
    np.testing.assert_allclose(back, (x, y), atol=1e-6)
    g = GeoRef.from_crs("EPSG:32632", 480000.0, 5520000.0)
    assert g.name == "EPSG:32632" and "+proj=utm" in g.proj


def test_georeferenced_field_round_trips_through_netcdf_with_a_grid_mapping(tmp_path):
    from nbtrack.plume import write_field

    lon, lat, v = latlon_plume(dlat=0.001, dlon=0.0015)
    f = read_field(write(tmp_path, hysplit_ds(lon, lat, v)))
    out = write_field(f, tmp_path / "back.nc")
    with xr.open_dataset(out) as ds:  # CF: x/y in the CRS, a grid mapping GIS tools read
        assert ds["concentration"].attrs["grid_mapping"] == "crs"
        assert ds["crs"].attrs["grid_mapping_name"] == "azimuthal_equidistant"
        assert float(ds["x"][0]) == pytest.approx(f.grid.x0 + f.georef.x_origin)
    back = read_field(out)  # the grid to rounding (x + origin - origin)
    assert back.grid.shape == f.grid.shape
    np.testing.assert_allclose([back.grid.x0, back.grid.y0, back.grid.dx], [f.grid.x0, f.grid.y0, f.grid.dx],
                               rtol=1e-12, atol=1e-8)
    np.testing.assert_array_equal(back.values, f.values)
    np.testing.assert_allclose(back.georef.to_lonlat(100.0, 200.0), f.georef.to_lonlat(100.0, 200.0), atol=1e-9)


def test_geotiff_in_epsg_4326_is_projected(tmp_path):
    rasterio = pytest.importorskip("rasterio")
    from rasterio.transform import Affine

    lon, lat, v = latlon_plume(dlat=0.0005, dlon=0.0008)
    north_up = v[::-1] * 1e9  # ug m-3, first row the northernmost
    dlon, dlat = lon[1] - lon[0], lat[1] - lat[0]
    t = Affine(dlon, 0.0, lon[0] - dlon / 2, 0.0, -dlat, lat[-1] + dlat / 2)
    path = tmp_path / "ll.tif"
    with rasterio.open(path, "w", driver="GTiff", width=v.shape[1], height=v.shape[0], count=1,
                       dtype="float64", transform=t, crs="EPSG:4326") as ds:
        ds.write(north_up, 1)
        ds.update_tags(units="µg/m³")
    f = read_field(path)
    nc = read_field(write(tmp_path, hysplit_ds(lon, lat, v)))
    assert f.georef is not None and f.grid == nc.grid
    np.testing.assert_allclose(f.values, nc.values, rtol=1e-9, atol=1e-30)


# --- 5. receptor tables --------------------------------------------------------------------------
PLOTFILE_HEAD = """\
* AERMOD ( 23132): nbtrack test fixture
* MODELING OPTIONS USED:   RegDFAULT  CONC  ELEV  RURAL
*         PLOT FILE OF  ANNUAL VALUES AVERAGED ACROSS     1 YEARS FOR SOURCE GROUP: ALL
*         FOR A TOTAL OF {n:5d} RECEPTORS.
*         FORMAT: (3(1X,F13.5),3(1X,F8.2),2X,A6,2X,A8,2X,I8.8,2X,A8)
*        X             Y      AVERAGE CONC    ZELEV    ZHILL    ZFLAG    AVE     GRP       NUM HRS   NET ID
* ____________  ____________  ____________  ______  ______  ______  ______  ________  ________  ________
"""


def write_plotfile(path, x, y, conc_ug):
    rows = [f" {a:13.5f} {b:13.5f} {c:13.5f} {10.0:8.2f} {10.0:8.2f} {0.0:8.2f}  ANNUAL  ALL       "
            f"00008760  GRID1   " for a, b, c in zip(x, y, conc_ug)]
    path.write_text(PLOTFILE_HEAD.format(n=len(rows)) + "\n".join(rows) + "\n")
    return path


def test_aermod_plotfile_in_utm_and_ug_is_gridded(tmp_path):
    e0, n0 = 470000.0, 5520000.0  # UTM 32N, near 49.8 N 8.6 E
    gx, gy = np.meshgrid(np.arange(0.0, 10001.0, 200.0), np.arange(0.0, 10001.0, 200.0))
    c = PLUME.concentration(gx, gy)  # kg m-3
    path = write_plotfile(tmp_path / "annual.plt", (gx + e0).ravel(), (gy + n0).ravel(), (c * 1e9).ravel())
    f = read_field(path, crs="EPSG:32632")
    assert f.grid.dx == pytest.approx(200.0) and (f.grid.x0, f.grid.y0) == (e0, n0)
    assert f.georef.name == "EPSG:32632"
    ok = c.ravel() > 1e-9  # >= 1 ug/m3: the table's 5 decimals are exact to 1e-5
    np.testing.assert_allclose(f.at(gx.ravel() + e0, gy.ravel() + n0)[ok], c.ravel()[ok], rtol=1e-5)
    text = " ".join(f.notes)
    assert "AERMOD" in text and "ug/m3" in text and "Delaunay" in text
    pyaermod = pytest.importorskip("pyaermod.aermod_outputs")  # cross-check the parse
    theirs = pyaermod.read_plotfile(path)
    assert theirs.n_records == gx.size
    np.testing.assert_allclose(theirs.values(), np.round(c.ravel() * 1e9, 5), rtol=1e-12)


def test_csv_table_outside_the_hull_is_zero(tmp_path):
    rng = np.random.default_rng(3)
    # receptors in a triangle: the grid's upper-left corner is outside their hull
    p = rng.uniform(0, 1000, (400, 2))
    p = p[p[:, 1] <= p[:, 0]]
    p = np.vstack([p, [[0, 0], [1000, 0], [1000, 1000]]])
    c = 1e-6 * np.exp(-((p[:, 0] - 700) ** 2 + (p[:, 1] - 300) ** 2) / 1e5)
    lines = ["x,y,conc [mg/m3]"] + [f"{a:.3f},{b:.3f},{v * 1e6:.9e}" for (a, b), v in zip(p, c)]
    path = tmp_path / "r.csv"
    path.write_text("\n".join(lines) + "\n")
    f = read_field(path, cell=20.0)
    assert f.grid.dx == 20.0 and f.values[-1, 0] == 0.0 and f.at(700.0, 300.0) == pytest.approx(1e-6, rel=0.05)
    assert "outside the receptors' convex hull set to 0" in f.description
    assert "mg/m3" in " ".join(f.notes)


# --- 6. units ------------------------------------------------------------------------------------
def test_ppm_with_molar_mass_is_converted_and_refused_without(tmp_path):
    path = write(tmp_path, metric_ds(concentration=(("y", "x"), blob() * 1e6, {"units": "ppmv"})))
    with pytest.raises(InputError, match="molar mass"):
        read_field(path)
    f = read_field(path, molar_mass=64.066)  # SO2, 25 C, 1 atm: 1 ppm = 2.62 mg m-3
    factor = 1e-6 * 64.066e-3 * P_DEFAULT / (R * T_DEFAULT)
    np.testing.assert_allclose(f.values, blob() * 1e6 * factor, rtol=1e-12)
    assert factor == pytest.approx(2.619e-6, rel=1e-3)
    cold = read_field(path, molar_mass=64.066, temperature=273.15, pressure=101325.0)
    assert cold.max == pytest.approx(f.max * T_DEFAULT / 273.15)
    with pytest.raises(InputError, match="temperature"):
        read_field(path, molar_mass=64.066, temperature=25.0)  # degrees C by mistake


@pytest.mark.parametrize("units", ["ug m-3", "µg/m³", "ug/m**3", "ug m^-3", "MICROGRAMS/M**3",
                                   "micrograms per cubic meter", "μg.m-3"])
def test_microgram_spellings(units):
    from nbtrack.plume.io import units_factor

    assert units_factor(units) == 1e-9


# --- 7. contours out -----------------------------------------------------------------------------
def test_geojson_contours_of_a_latlon_field_lie_within_a_cell_of_the_true_ones(tmp_path):
    """Read on a lat/lon grid (~40 m), contours written in lon/lat, compared in metres with the
    true contours (the plume on a 10 m metric grid). The source is at 20 m, so that the contours
    do not all meet in one point at the source. Measured: Hausdorff 34.1 / 36.2 / 34.9 m for
    1e-7 / 1e-6 / 1e-5 with 40.0 m cells (the ground-level default plume: 39.0 / 44.7 / 49.5 m,
    its contours' tips at the source being the worst places)."""
    import shapely
    from shapely.geometry import shape

    plume = GaussianPlume(source_height=20.0)
    lon, lat, v = latlon_plume(dlat=0.00036, dlon=0.00056, plume=plume)
    f = read_field(write(tmp_path, hysplit_ds(lon, lat, v)))
    out = write_field_contours(f, tmp_path / "c.geojson", PAPER_LEVELS)
    doc = json.loads(out.read_text())
    assert doc["type"] == "FeatureCollection" and len(doc["features"]) == 3
    truth_grid = Grid.from_extent(0.0, 10000.0, 0.0, 10000.0, 10.0)
    truth = plume.field(truth_grid)
    to_gen = Transformer.from_crs("EPSG:4326", GEN, always_xy=True)
    for feat, level in zip(doc["features"], PAPER_LEVELS):
        assert feat["properties"]["level_kg_m3"] == level and feat["geometry"]["type"] == "MultiPolygon"
        ll = shape(feat["geometry"])
        assert ll.is_valid and shapely.is_ccw(ll.geoms[0].exterior)  # RFC 7946 winding
        assert -180 < ll.bounds[0] < 180 and 40 < ll.bounds[1] < 60  # lon/lat
        metres = shapely.transform(ll, lambda xy: np.column_stack(to_gen.transform(xy[:, 0], xy[:, 1])))
        true = superlevel_geometry(truth.log10(), truth_grid, level)
        d = shapely.hausdorff_distance(metres.boundary, true.boundary)
        assert d <= f.grid.dx, (level, d, f.grid.dx)


def test_geojson_in_metres_names_the_crs(tmp_path):
    f = Field(GRID, blob())
    doc = json.loads(write_field_contours(f, tmp_path / "m.geojson", [1e-7], crs="EPSG:32632").read_text())
    assert doc["crs"]["properties"]["name"] == "EPSG:32632"
    x0, y0, x1, y1 = shape_bounds(doc["features"][0]["geometry"])
    assert GRID.xmin <= x0 < x1 <= GRID.xmax and GRID.ymin <= y0 < y1 <= GRID.ymax
    plain = json.loads(write_field_contours(f, tmp_path / "p.geojson", [1e-7]).read_text())
    assert "crs" not in plain and plain["features"][0]["properties"]["crs"].startswith("local metres")


def shape_bounds(geometry):
    from shapely.geometry import shape

    return shape(geometry).bounds


def test_superlevel_set_with_a_hole():
    g = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
    xx, yy = np.meshgrid(g.x, g.y)
    r = np.hypot(xx - 500, yy - 500)
    ring = 1e-5 * np.exp(-((r - 250.0) / 60.0) ** 2)  # a doughnut
    geom = superlevel_geometry(np.log10(np.maximum(ring, 1e-12)), g, 1e-6)
    assert len(geom.geoms) == 1 and len(geom.geoms[0].interiors) == 1
    assert geom.area == pytest.approx(np.sum(ring >= 1e-6) * 100.0, rel=0.03)


# --- 8. the command prints what it did -----------------------------------------------------------
def test_plume_command_reports_the_projection_and_writes_geojson(tmp_path, capsys):
    lon, lat, v = latlon_plume(dlat=0.0009, dlon=0.0014)
    path = write(tmp_path, hysplit_ds(lon, lat, v * 1e9, units="ug/m3"), "ll.nc")
    gj = tmp_path / "true.geojson"
    assert main(["plume", str(path), "--geojson", str(gj), "--cell", "100"]) == 0
    out = capsys.readouterr().out
    for word in ("squeezed", "azimuthal-equidistant", "100 m", "converted", "georeferenced"):
        assert word in out
    assert len(json.loads(gj.read_text())["features"]) == 3


def test_plume_command_reads_an_aermod_file_with_crs(tmp_path, capsys):
    gx, gy = np.meshgrid(np.arange(0.0, 3001.0, 250.0), np.arange(0.0, 3001.0, 250.0))
    c = 1e-6 * np.exp(-((gx - 1500) ** 2 + (gy - 1500) ** 2) / 4e5)
    path = write_plotfile(tmp_path / "a.plt", (gx + 470000).ravel(), (gy + 5520000).ravel(), (c * 1e9).ravel())
    assert main(["plume", str(path), "--crs", "EPSG:32632"]) == 0
    out = capsys.readouterr().out
    assert "AERMOD" in out and "EPSG:32632" in out
    assert main(["plume", str(path), "--units", "furlongs"]) == 2
