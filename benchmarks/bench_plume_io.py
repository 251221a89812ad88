"""Reading speed of real plume layouts (issue 15): goals 1000 x 1000 NetCDF < 2 s, 10,000 receptors < 5 s.

    python benchmarks/bench_plume_io.py

Prints the median of 5 runs (min..max) for: a 1000 x 1000 metric NetCDF with rounded
coordinates (snapped), a 1000 x 1000 latitude/longitude NetCDF (projected and resampled),
and a 10,000-receptor AERMOD PLOTFILE in UTM (gridded at the receptors' spacing, and at 10 m).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import xarray as xr

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from nbtrack.plume import DEFAULT_GRID, DEFAULT_PLUME, read_field  # noqa: E402


def timed(fn, n=5):
    times = []
    for _ in range(n):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), min(times), max(times), out


def main() -> None:
    tmp = Path(tempfile.mkdtemp())
    rng = np.random.default_rng(0)
    g = DEFAULT_GRID
    f = DEFAULT_PLUME.field(g)
    x = np.round(g.x + rng.uniform(-1e-3, 1e-3, g.nx), 3)
    y = np.round(g.y + rng.uniform(-1e-3, 1e-3, g.ny), 3)
    metric = tmp / "metric.nc"
    xr.Dataset({"c": (("y", "x"), f.values * 1e9, {"units": "ug m-3"})},
               coords={"x": ("x", x, {"units": "m"}), "y": ("y", y, {"units": "m"})}).to_netcdf(metric)

    lat = 49.9 + (np.arange(1000) - 500) * 9e-5
    lon = 8.65 + (np.arange(1000) - 500) * 1.4e-4
    from pyproj import Transformer

    lo, la = np.meshgrid(lon, lat)
    gx, gy = Transformer.from_crs("EPSG:4326", "+proj=tmerc +lat_0=49.9 +lon_0=8.65 +x_0=5000 "
                                  "+y_0=5000 +datum=WGS84 +units=m", always_xy=True).transform(lo, la)
    geo = tmp / "latlon.nc"
    xr.Dataset({"TEST": (("time", "levels", "latitude", "longitude"),
                         DEFAULT_PLUME.concentration(gx, gy)[None, None], {"units": "kg m-3"})},
               coords={"time": [0.0], "levels": ("levels", [10.0], {"units": "m"}),
                       "latitude": ("latitude", lat, {"units": "degrees_north"}),
                       "longitude": ("longitude", lon, {"units": "degrees_east"})}).to_netcdf(geo)

    rx, ry = rng.uniform(0, 10000, 10_000), rng.uniform(0, 10000, 10_000)
    rc = DEFAULT_PLUME.concentration(rx, ry) * 1e9
    plt = tmp / "plotfile.plt"
    rows = [f" {a + 470000:13.5f} {b + 5520000:13.5f} {c:13.5f}    10.00    10.00     0.00  ANNUAL  ALL"
            for a, b, c in zip(rx, ry, rc)]
    plt.write_text("* AERMOD ( 23132): bench\n*         PLOT FILE OF  ANNUAL VALUES\n"
                   "*        X             Y      AVERAGE CONC    ZELEV    ZHILL    ZFLAG    AVE     GRP\n"
                   + "\n".join(rows) + "\n")

    for label, fn in (("1000 x 1000 NetCDF, metres (snapped)", lambda: read_field(metric)),
                      ("1000 x 1000 NetCDF, lat/lon (projected)", lambda: read_field(geo)),
                      ("10,000-receptor AERMOD PLOTFILE (UTM)", lambda: read_field(plt, crs="EPSG:32632")),
                      ("10,000-receptor AERMOD PLOTFILE (UTM), --cell 10",
                       lambda: read_field(plt, crs="EPSG:32632", cell=10.0))):
        med, lo_, hi, fld = timed(fn)
        g2 = fld.grid
        print(f"{label}: {med:.3f} s (min {lo_:.3f}, max {hi:.3f}) -> {g2.nx} x {g2.ny} cells of {g2.dx:.4g} m")


if __name__ == "__main__":
    main()
