"""NetCDF fields in time (issue 16): CF time units and calendars, time_bnds, increasing times, lazy
frames, the written puff series."""

import numpy as np
import pytest
import xarray as xr

from nbtrack.config import Puff, WindPoint
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import PuffField, read_field
from nbtrack.plume import write_series

GRID = Grid(5.0, 5.0, 10.0, 8, 6)


def frames(n):
    rng = np.random.default_rng(3)
    return 10.0 ** rng.uniform(-9, -5, (n,) + GRID.shape)


def series(tmp_path, times, attrs, bounds=None, name="s.nc"):
    ds = xr.Dataset({"concentration": (("time", "y", "x"), frames(len(times)), {"units": "kg m-3"})},
                    coords={"time": ("time", np.asarray(times, dtype=float), attrs),
                            "x": ("x", GRID.x, {"units": "m"}), "y": ("y", GRID.y, {"units": "m"})})
    if bounds is not None:
        ds["time_bnds"] = (("time", "nv"), np.asarray(bounds, dtype=float))
        ds["time"].attrs["bounds"] = "time_bnds"
    path = tmp_path / name
    ds.to_netcdf(path)
    return path


@pytest.mark.parametrize("times, attrs, seconds", [
    ([0, 10, 25], {"units": "minutes since 2024-06-01 12:00"}, [0, 600, 1500]),
    ([3.5, 4.0], {"units": "hours"}, [0, 1800]),
    # noleap: 28 Feb -> 1 Mar is one day; 360_day: every month has 30 days
    ([58, 59], {"units": "days since 2023-01-01", "calendar": "noleap"}, [0, 86400]),
    ([29, 30], {"units": "days since 2023-02-01", "calendar": "360_day"}, [0, 86400]),
])
def test_cf_time_units_and_calendars(tmp_path, times, attrs, seconds):
    f = read_field(series(tmp_path, times, attrs))
    assert f.is_dynamic
    np.testing.assert_allclose(f.times, seconds)
    np.testing.assert_array_equal(f.frame(seconds[-1]).values, frames(len(times))[-1])


def test_field_time_zero_is_the_first_frame_and_named_in_the_notes(tmp_path):
    f = read_field(series(tmp_path, [60, 120], {"units": "minutes since 2024-06-01 00:00"}))
    assert f.span == (0.0, 3600.0)
    assert any("2024-06-01 01:00:00" in n for n in f.notes)


def test_time_bnds_place_each_mean_at_its_window_centre(tmp_path):
    """10-minute means time-stamped at their window ends (0:10, 0:20, 0:40; uneven) stand for 0:05,
    0:15, 0:35: frames at 0, 600, 1800 s of field time."""
    path = series(tmp_path, [10, 20, 40], {"units": "minutes since 2024-06-01 00:00"},
                  bounds=[[0, 10], [10, 20], [30, 40]])
    f = read_field(path)
    np.testing.assert_allclose(f.times, [0.0, 600.0, 1800.0])
    assert any("centres" in n and "time_bnds" in n for n in f.notes)
    assert any("00:05:00" in n for n in f.notes)


@pytest.mark.parametrize("times, bounds, words", [
    ([0, 20, 10], None, ["time", "not increasing at frame 2"]),
    ([0, 0], None, ["time", "not increasing at frame 1"]),
    ([5, 15], [[0, 10], [20, 10]], ["time_bnds", "window 1"]),
])
def test_bad_times_are_refused_naming_them(tmp_path, times, bounds, words):
    path = series(tmp_path, times, {"units": "seconds since 2024-01-01"}, bounds=bounds)
    with pytest.raises(InputError) as info:
        read_field(path)
    for w in words:
        assert w in str(info.value)
    assert str(path) in str(info.value)


def test_bad_time_units_are_refused(tmp_path):
    with pytest.raises(InputError, match="time.units"):
        read_field(series(tmp_path, [0, 1], {"units": "fortnights"}))
    with pytest.raises(InputError, match="time.units"):
        read_field(series(tmp_path, [0, 1], {"units": "days since someday", "calendar": "standard"}, name="b.nc"))


def test_frames_are_read_lazily(tmp_path):
    f = read_field(series(tmp_path, np.arange(12) * 600.0, {"units": "s"}))
    assert f.loads == 0  # reading the file reads no frame into the series
    for t in np.arange(0.0, 1800.0, 60.0):
        f.at(40.0, 30.0, t)
    assert f.loads == 4 and len(f._cache) <= 3  # frames 0..3 only, at most 3 resident


def test_a_written_puff_series_reads_back_at_its_frames(tmp_path):
    puff = PuffField(Puff(extent=(0.0, 2000.0, 0.0, 2000.0), cell=20.0,
                          wind=(WindPoint(t=0.0, direction=225.0), WindPoint(t=3600.0, direction=270.0))))
    path = write_series(puff, [0.0, 900.0, 1800.0], tmp_path / "p.nc")
    f = read_field(path)
    np.testing.assert_allclose(f.times, [0.0, 900.0, 1800.0])
    np.testing.assert_array_equal(f.frame(900.0).values, puff.frame(900.0).values)
    means = read_field(write_series(puff, [900.0, 1800.0], tmp_path / "m.nc", window=900.0, window_samples=3))
    np.testing.assert_allclose(means.times, [0.0, 900.0])  # centres 450 s and 1350 s
    expected = np.mean([puff.frame(t).values for t in (150.0, 450.0, 750.0)], axis=0)
    np.testing.assert_allclose(means.frame(0.0).values, expected, rtol=1e-12)
