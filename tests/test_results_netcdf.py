"""reconstruction.nc written with netCDF4 directly is the file xarray wrote (issue 19 item 3)."""

import netCDF4
import numpy as np
import pyproj
import pytest
import xarray as xr

from nbtrack.grid import Grid
from nbtrack.plume.geo import GeoRef
from nbtrack.plume.io import cf_dataset
from nbtrack.sim.recorder import write_reconstruction


def _xarray_reconstruction(path, grid, rec_log10, true_log10, floor, georef):
    """The writer before issue 19b: the CF dataset through xarray."""
    attrs = {"units": "kg m-3"}
    ds = cf_dataset(grid, {
        "reconstruction": (10.0 ** rec_log10, {**attrs, "long_name": (
            "linear interpolation of the samples over their Delaunay triangulation in log10 space; "
            f"floor {floor:g} kg m-3 outside their hull")}),
        "concentration": (10.0 ** true_log10, {**attrs, "long_name": "true concentration"}),
    }, georef)
    packed = {"dtype": "float32", "zlib": True, "complevel": 4}
    ds.to_netcdf(path, encoding={"reconstruction": packed, "concentration": packed})


def _attrs(var):
    return {k: var.getncattr(k) for k in var.ncattrs()}


def _same_attrs(a: dict, b: dict) -> bool:
    return list(a) == list(b) and all(
        a[k] == b[k] if isinstance(a[k], str) else np.array_equal(a[k], b[k], equal_nan=True) for k in a)


@pytest.mark.parametrize("georeferenced", [False, True])
def test_reconstruction_file_equals_the_xarray_one(tmp_path, georeferenced):
    rng = np.random.default_rng(7)
    grid = Grid(-500.0, 250.0, 10.0, 60, 40)
    rec = rng.uniform(-12.5, -4.0, grid.shape)
    truth = rng.uniform(-12.0, -5.0, grid.shape)
    georef = GeoRef(pyproj.CRS.from_epsg(32632).to_wkt(), 5e5, 5e6, "test") if georeferenced else None
    old, new = tmp_path / "old.nc", tmp_path / "new.nc"
    _xarray_reconstruction(old, grid, rec, truth, 1e-12, georef)
    write_reconstruction(new, grid, rec, truth, 1e-12, georef)
    with xr.open_dataset(old) as a, xr.open_dataset(new) as b:
        assert a.identical(b)
        assert ("crs" in b) == georeferenced
    with netCDF4.Dataset(old) as a, netCDF4.Dataset(new) as b:
        assert a.data_model == b.data_model == "NETCDF4"
        assert _same_attrs(_attrs(a), _attrs(b))
        assert list(a.variables) == list(b.variables)
        for name in a.variables:
            va, vb = a[name], b[name]
            va.set_auto_mask(False)
            vb.set_auto_mask(False)
            assert (va.dtype, va.dimensions, va.filters(), va.chunking()) == \
                   (vb.dtype, vb.dimensions, vb.filters(), vb.chunking()), name
            assert _same_attrs(_attrs(va), _attrs(vb)), name
            assert np.array_equal(va[...], vb[...], equal_nan=True), name
