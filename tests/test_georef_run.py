"""A mission in a field given on a lat/lon grid (issue 15): read, flown, written back in lon/lat.

The field is a Gaussian blob defined in its own transverse-Mercator frame at 49.9 N and sampled at
the nodes of a lat/lon grid of ~20 m. One vehicle maps the 1e-5 level for 25 simulated minutes;
the run's ``contours.geojson`` (lon/lat) is then compared, in that independent frame, with the
blob's true contour, and the lon/lat columns of ``samples.csv`` with the blob itself.
"""

import json

import numpy as np
import pytest
import shapely
import xarray as xr
from pyproj import CRS, Transformer
from shapely.geometry import shape

from nbtrack import cli
from nbtrack.grid import Grid
from nbtrack.plume import superlevel_geometry

LAT0, LON0 = 49.9, 8.65
FRAME = CRS.from_proj4(f"+proj=tmerc +lat_0={LAT0} +lon_0={LON0} +k=1 +x_0=1600 +y_0=1600 "
                       "+datum=WGS84 +units=m +no_defs")
TO_FRAME = Transformer.from_crs("EPSG:4326", FRAME, always_xy=True)


def blob(x, y):
    """kg m-3 in the frame's metres: 1e-5 on a circle of ~593 m around (1600, 1600)."""
    return 3e-5 * np.exp(-((x - 1600.0) ** 2 + (y - 1600.0) ** 2) / (2 * 400.0**2))


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ll")
    dlat, dlon = 20 / 111_000, 20 / (111_000 * np.cos(np.radians(LAT0)))
    lat = np.arange(LAT0 - 0.0150, LAT0 + 0.0150 + 1e-12, dlat)
    lon = np.arange(LON0 - 0.0233, LON0 + 0.0233 + 1e-12, dlon)
    x, y = TO_FRAME.transform(*np.meshgrid(lon, lat))
    xr.Dataset({"conc": (("lat", "lon"), blob(x, y), {"units": "kg m-3"})},
               coords={"lat": ("lat", lat, {"units": "degrees_north"}),
                       "lon": ("lon", lon, {"units": "degrees_east"})}).to_netcdf(tmp / "ll.nc")
    (tmp / "s.toml").write_text(f'name = "ll"\nduration = 1500.0\nplume = "{tmp / "ll.nc"}"\n'
                                "[[vehicles]]\nstart = [900.0, 1600.0]\nlevel = 1e-5\n")
    assert cli.main(["run", str(tmp / "s.toml"), "--out", str(tmp / "r"), "--quiet"]) == 0
    return tmp / "r"


def test_contours_geojson_lies_within_one_cell_of_the_true_contour(flown):
    doc = json.loads((flown / "contours.geojson").read_text())
    (feature,) = doc["features"]
    assert feature["properties"]["level_kg_m3"] == 1e-5
    lonlat = shape(feature["geometry"])
    assert 8.6 < lonlat.bounds[0] < 8.7 and 49.8 < lonlat.bounds[1] < 50.0  # RFC 7946: lon, lat
    metres = shapely.transform(lonlat, lambda xy: np.column_stack(TO_FRAME.transform(xy[:, 0], xy[:, 1])))
    fine = Grid.from_extent(0.0, 3200.0, 0.0, 3200.0, 5.0)
    xx, yy = np.meshgrid(fine.x, fine.y)
    true = superlevel_geometry(np.log10(blob(xx, yy)), fine, 1e-5)
    metrics = json.loads((flown / "metrics.json").read_text())
    assert metrics["levels"][0]["coverage"] == pytest.approx(1.0, abs=0.02)
    assert shapely.hausdorff_distance(metres.boundary, true.boundary) <= 20.1  # one cell of ~20 m


def test_samples_carry_lon_lat_that_place_them_on_the_blob(flown):
    rows = np.genfromtxt(flown / "samples.csv", delimiter=",", names=True)
    x, y = TO_FRAME.transform(rows["lon"], rows["lat"])
    assert np.median(np.abs(np.log10(blob(x, y) / rows["true_kg_m3"]))) < 0.01
    with xr.open_dataset(flown / "reconstruction.nc") as ds:
        assert ds["reconstruction"].attrs["grid_mapping"] == "crs" and "crs_wkt" in ds["crs"].attrs
