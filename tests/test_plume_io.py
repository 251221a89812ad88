"""Reading and writing fields: NetCDF (CF-style) and GeoTIFF, and every malformed-file error."""

import numpy as np
import pytest
import xarray as xr

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import Field, read_field, write_field
from nbtrack.plume.io import units_factor

GRID = Grid(x0=1005.0, y0=-495.0, dx=10.0, nx=7, ny=5)


def sample_values():
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    return 1e-6 * np.exp(-((xx - 1030) ** 2 + (yy + 470) ** 2) / 800.0)


def dataset(values=None, x=None, y=None, units="kg m-3", name="concentration", dims=("y", "x")):
    """A CF-style dataset as a user's model might write it."""
    values = sample_values() if values is None else values
    attrs = {} if units is None else {"units": units}
    return xr.Dataset({name: (dims, values, attrs)},
                      coords={"x": ("x", GRID.x if x is None else x, {"units": "m"}),
                              "y": ("y", GRID.y if y is None else y, {"units": "m"})})


def write(tmp_path, ds, name="f.nc"):
    path = tmp_path / name
    ds.to_netcdf(path)
    return path


# --- NetCDF ----------------------------------------------------------------------------
def test_netcdf_round_trip_is_lossless(tmp_path):
    rng = np.random.default_rng(0)
    f = Field(GRID, rng.random(GRID.shape) * 1e-5, "random")
    back = read_field(write_field(f, tmp_path / "r.nc"))
    assert back.grid == f.grid
    np.testing.assert_array_equal(back.values, f.values)
    assert "random" in back.description
    ds = xr.open_dataset(tmp_path / "r.nc")
    assert ds["concentration"].attrs["units"] == "kg m-3"
    assert ds["concentration"].dims == ("y", "x")
    assert ds["x"].attrs["units"] == "m" and ds.attrs["Conventions"].startswith("CF")


def test_default_plume_round_trip(tmp_path):
    from nbtrack.plume import default_plume

    f = default_plume()
    back = read_field(write_field(f, tmp_path / "d.nc"))
    assert back.grid == f.grid
    np.testing.assert_array_equal(back.values, f.values)


@pytest.mark.parametrize("units, factor", [("kg m-3", 1.0), ("kg/m3", 1.0), ("g m-3", 1e-3),
                                           ("mg m-3", 1e-6), ("mg/m^3", 1e-6), ("µg m-3", 1e-9),
                                           ("ug/m3", 1e-9), ("μg m-3", 1e-9)])
def test_units_are_converted_to_kg_per_m3(tmp_path, units, factor):
    f = read_field(write(tmp_path, dataset(units=units)))
    np.testing.assert_allclose(f.values, sample_values() * factor, rtol=1e-15)


def test_decreasing_y_transposed_and_singleton_time_are_accepted(tmp_path):
    v = sample_values()
    ds = dataset(values=v[::-1].T, y=GRID.y[::-1], dims=("x", "y"))
    ds = ds.expand_dims(time=[0.0])
    f = read_field(write(tmp_path, ds))
    assert f.grid == GRID
    np.testing.assert_allclose(f.values, v, rtol=1e-15)


def test_variable_is_picked_by_name_among_several(tmp_path):
    ds = dataset()
    ds["dosage"] = (("y", "x"), sample_values() * 60, {"units": "kg m-3"})
    with pytest.raises(InputError, match="single concentration variable"):
        read_field(write(tmp_path, ds.rename({"concentration": "c1"})))
    assert read_field(write(tmp_path, ds, "g.nc")).max == pytest.approx(sample_values().max())
    assert read_field(tmp_path / "g.nc", variable="dosage").max == pytest.approx(60 * sample_values().max())


def bad_x_nonmonotonic():
    x = GRID.x.copy()
    x[[2, 3]] = x[[3, 2]]
    return dataset(x=x)


def bad_y_irregular():
    y = GRID.y.copy()
    y[-1] += 3.0
    return dataset(y=y)


def bad_nan():
    v = sample_values()
    v[2, 3] = np.nan
    return dataset(values=v)


def bad_negative():
    return dataset(values=sample_values() - 5e-7)


def bad_time_units():
    ds = dataset()
    return ds.expand_dims(time=[0.0, 1.0])  # two frames (a field in time) whose times have no units


def bad_no_grid_variable():
    return xr.Dataset({"release": ("t", np.ones(3), {"units": "kg"})},
                      coords={"t": np.arange(3.0)})


def bad_degrees():
    ds = dataset()
    ds["x"].attrs["units"] = "degrees_east"
    return ds


def bad_rectangular_cells():
    return dataset(y=GRID.y[0] + 20.0 * np.arange(GRID.ny))


def bad_no_coordinates():
    return xr.Dataset({"concentration": (("y", "x"), sample_values(), {"units": "kg m-3"})})


@pytest.mark.parametrize("make, words", [
    (lambda: dataset(units=None), ["units", "None"]),
    (lambda: dataset(units="ppm"), ["ppm", "molar mass"]),
    (lambda: dataset(units="furlongs"), ["units", "furlongs", "kg m-3"]),
    (bad_x_nonmonotonic, ["coordinate x", "not monotonic"]),
    (bad_y_irregular, ["coordinate y", "irregular"]),
    (bad_nan, ["NaN", "iy=2, ix=3"]),
    (bad_negative, ["negative"]),
    (bad_time_units, ["time.units", "since"]),
    (bad_no_grid_variable, ["variable", "(y, x)"]),
    (bad_degrees, ["x.units", "degrees_east"]),
    (bad_rectangular_cells, ["square cells"]),
    (bad_no_coordinates, ["coordinate x"]),
], ids=["missing-units", "ppm", "unknown-units", "non-monotonic", "irregular", "nan",
        "negative", "time-units", "no-variable", "degrees", "rectangular", "no-coords"])
def test_malformed_netcdf_gives_a_clear_error(tmp_path, make, words):
    path = write(tmp_path, make())
    with pytest.raises(InputError) as info:
        read_field(path)
    message = str(info.value)
    assert str(path) in message
    for word in words:
        assert word in message


def test_unreadable_missing_and_unknown_files(tmp_path):
    junk = tmp_path / "junk.nc"
    junk.write_bytes(b"this is not a netcdf file\x00\x01")
    with pytest.raises(InputError, match="readable NetCDF"):
        read_field(junk)
    with pytest.raises(InputError, match="existing"):
        read_field(tmp_path / "missing.nc")
    other = tmp_path / "f.csv"
    other.write_text("1,2\n")
    with pytest.raises(InputError, match=r"\.nc"):
        read_field(other)
    with pytest.raises(InputError, match="existing folder"):
        write_field(Field(GRID, sample_values()), tmp_path / "no" / "f.nc")


def test_units_factor_refuses_mixing_ratios():
    for text in ("ppm", "ppmv", "ppb", "mol/mol"):
        with pytest.raises(InputError, match="molar mass"):
            units_factor(text)
    assert units_factor("kg m**-3") == 1.0 and units_factor("ng m-3") == 1e-12


# --- GeoTIFF ---------------------------------------------------------------------------
rasterio = pytest.importorskip("rasterio")
from rasterio.transform import Affine  # noqa: E402


def from_origin(west, north, xsize, ysize):
    """North-up transform (rasterio's own from_origin warns about Affine '*')."""
    return Affine(xsize, 0.0, west, 0.0, -ysize, north)


def write_tiff(path, values, transform, units="kg m-3", nodata=None, crs=None):
    with rasterio.open(path, "w", driver="GTiff", width=values.shape[1], height=values.shape[0],
                       count=1, dtype="float64", transform=transform, nodata=nodata,
                       crs=crs) as ds:
        ds.write(values, 1)
        if units:
            ds.update_tags(units=units)
    return path


def test_geotiff_round_trip(tmp_path):
    f = Field(GRID, sample_values(), "tiff test")
    back = read_field(write_field(f, tmp_path / "f.tif"))
    assert back.grid == f.grid
    np.testing.assert_array_equal(back.values, f.values)


def test_geotiff_from_another_tool_north_up_in_mg(tmp_path):
    v = sample_values()
    north_up = v[::-1] * 1e6  # mg m-3, first row is the top (largest y)
    path = write_tiff(tmp_path / "u.tif", north_up, from_origin(GRID.xmin, GRID.ymax, 10.0, 10.0),
                      units="mg m-3", crs="EPSG:32632")
    f = read_field(path)
    assert f.grid == GRID
    np.testing.assert_allclose(f.values, v, rtol=1e-12)


@pytest.mark.parametrize("kwargs, word", [
    (dict(units=None), "units"),
    (dict(units="ppm"), "molar mass"),
    (dict(nodata=-9999.0), "nodata"),
    (dict(transform=Affine(10.0, 1.0, 0.0, 0.0, -10.0, 50.0)), "rotation"),
    (dict(transform=from_origin(0.0, 50.0, 10.0, 20.0)), "square"),
    (dict(crs="EPSG:2263"), "projected CRS in metres"),  # US feet (EPSG:4326 is now projected: issue 15)
])
def test_malformed_geotiff_gives_a_clear_error(tmp_path, kwargs, word):
    v = sample_values()[::-1].copy()
    if "nodata" in kwargs:
        v[0, 0] = kwargs["nodata"]
    args = dict(transform=from_origin(0.0, 50.0, 10.0, 10.0), units="kg m-3") | kwargs
    path = write_tiff(tmp_path / "bad.tif", v, **args)
    with pytest.raises(InputError, match=word):
        read_field(path)


@pytest.mark.filterwarnings("ignore::rasterio.errors.NotGeoreferencedWarning")  # on writing
def test_geotiff_without_georeferencing(tmp_path):
    path = tmp_path / "plain.tif"
    with rasterio.open(path, "w", driver="GTiff", width=4, height=3, count=1,
                       dtype="float64") as ds:
        ds.write(np.ones((3, 4)), 1)
        ds.update_tags(units="kg m-3")
    with pytest.raises(InputError, match="georeferenced"):
        read_field(path)


def test_named_variable_off_the_grid(tmp_path):
    ds = dataset()
    ds["total"] = ("x", np.ones(GRID.nx), {"units": "kg m-3"})
    with pytest.raises(InputError, match=r"dims.*\(y, x\)"):
        read_field(write(tmp_path, ds), variable="total")


def test_unreadable_geotiff(tmp_path):
    junk = tmp_path / "junk.tif"
    junk.write_bytes(b"not a tiff")
    with pytest.raises(InputError, match="readable GeoTIFF"):
        read_field(junk)


def test_geotiff_without_rasterio_says_how_to_install(tmp_path, monkeypatch):
    path = write_field(Field(GRID, sample_values()), tmp_path / "f.tif")
    monkeypatch.setitem(__import__("sys").modules, "rasterio", None)  # import now fails
    with pytest.raises(InputError, match=r"nbtrack\[geotiff\]"):
        read_field(path)
