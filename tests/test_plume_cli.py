"""``nbtrack plume``: writes a CF NetCDF xarray opens, and a PNG; bad input exits 2."""

import numpy as np
import xarray as xr

from nbtrack.cli import main
from nbtrack.grid import Grid
from nbtrack.plume import Field, write_field


def test_plume_command_writes_netcdf_and_png(tmp_path, capsys):
    nc, png = tmp_path / "p.nc", tmp_path / "p.png"
    assert main(["plume", "--out", str(nc), "--png", str(png)]) == 0
    out = capsys.readouterr().out
    assert out.count("closed") == 3 and "NOT closed" not in out
    assert "start positions" in out
    with xr.open_dataset(nc) as ds:
        assert ds["concentration"].attrs["units"] == "kg m-3"
        assert ds["concentration"].shape == (1000, 1000)
        assert float(ds["x"][0]) == 5.0 and ds["x"].attrs["units"] == "m"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert png.stat().st_size > 20_000


def test_plume_command_shows_a_users_field(tmp_path, capsys):
    g = Grid.from_extent(0.0, 2000.0, 0.0, 2000.0, 20.0)
    xx, yy = np.meshgrid(g.x, g.y)
    src = write_field(Field(g, 1e-5 * np.exp(-((xx - 1e3) ** 2 + (yy - 1e3) ** 2) / 2e5)),
                      tmp_path / "mine.nc")
    png = tmp_path / "mine.png"
    assert main(["plume", str(src), "--png", str(png)]) == 0
    assert png.exists()
    assert "mine.nc" in capsys.readouterr().out


def test_plume_command_reports_bad_input_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.nc"
    xr.Dataset({"c": (("y", "x"), np.ones((3, 3)))},
               coords={"x": np.arange(3.0), "y": np.arange(3.0)}).to_netcdf(bad)
    assert main(["plume", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "units" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
