"""nbtrack.plume.Field: validation, bilinear queries, log10, level geometry."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import Field

GRID = Grid(x0=5.0, y0=105.0, dx=10.0, nx=6, ny=4)


def plane(a=2.0, b=-0.5, c=0.01, d=100.0):
    """A field that bilinear interpolation reproduces exactly: d + a x + b y + c x y."""
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    return Field(GRID, d + a * xx + b * yy + c * xx * yy, "plane"), (a, b, c, d)


def test_values_are_a_read_only_float_copy():
    raw = np.ones(GRID.shape, dtype=np.float32)
    f = Field(GRID, raw)
    raw[0, 0] = 5.0
    assert f.values.dtype == np.float64 and f.values[0, 0] == 1.0
    with pytest.raises(ValueError):
        f.values[0, 0] = 2.0
    assert f.units == "kg m-3"


@pytest.mark.parametrize("values, word", [
    (np.ones((6, 4)), "shape"),
    (np.ones(24), "shape"),
    (np.where(np.eye(4, 6) > 0, np.nan, 1.0), "NaN"),
    (np.where(np.eye(4, 6) > 0, -1e-20, 1.0), "negative"),
    (np.full((4, 6), np.inf), "infinite"),
])
def test_constructor_names_the_problem(values, word):
    with pytest.raises(InputError, match=word):
        Field(GRID, values)


def test_at_cell_centres_returns_the_cells_values():
    f, _ = plane()
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    np.testing.assert_allclose(f.at(xx, yy), f.values, rtol=1e-14)


def test_at_is_bilinear_between_centres():
    f, (a, b, c, d) = plane()
    rng = np.random.default_rng(1)
    x = rng.uniform(GRID.x[0], GRID.x[-1], 200)
    y = rng.uniform(GRID.y[0], GRID.y[-1], 200)
    np.testing.assert_allclose(f.at(x, y), d + a * x + b * y + c * x * y, rtol=1e-12)
    assert f.at(x.reshape(20, 10), y.reshape(20, 10)).shape == (20, 10)
    assert np.ndim(f.at(10.0, 110.0)) == 0


def test_at_clamps_to_edge_values_outside():
    f, _ = plane()
    assert f.at(-1e6, GRID.y[0]) == pytest.approx(f.values[0, 0])
    assert f.at(1e6, 1e6) == pytest.approx(f.values[-1, -1])
    assert f.at(GRID.xmin, GRID.y[2]) == pytest.approx(f.values[2, 0])  # outer half cell
    with pytest.raises(InputError):
        f.at(np.nan, 0.0)


def test_log10_clips_at_the_floor():
    v = np.zeros(GRID.shape)
    v[1, 2] = 1e-6
    f = Field(GRID, v)
    lg = f.log10()
    assert lg[1, 2] == pytest.approx(-6.0) and lg[0, 0] == pytest.approx(-12.0)
    assert f.log10(floor=1e-9)[0, 0] == pytest.approx(-9.0)
    with pytest.raises(InputError):
        f.log10(floor=0.0)


def test_level_region_geometry():
    g = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
    xx, yy = np.meshgrid(g.x, g.y)
    blob = np.exp(-((xx - 500) ** 2 + (yy - 400) ** 2) / (2 * 100.0 ** 2))
    r = Field(g, blob).level_region(np.exp(-0.5 * 2.0 ** 2))  # the 200 m-radius disc
    assert r.closed and r.components == 1 and r.holes == 0
    assert r.margin == pytest.approx(205.0, abs=10.0)       # 400 - 200, to cell centres
    assert r.width == pytest.approx(400.0, abs=20.0)
    ring = Field(g, np.where(np.hypot(xx - 500, yy - 500) < 200, 0.0, blob))
    assert ring.level_region(1e-3).holes == 1
    assert not Field(g, np.ones(g.shape)).level_region(0.5).closed


@settings(max_examples=60, deadline=None)
@given(x=st.floats(-1e5, 1e5), y=st.floats(-1e5, 1e5), seed=st.integers(0, 2**16))
def test_at_stays_within_the_values_range(x, y, seed):
    v = np.random.default_rng(seed).random(GRID.shape) * 1e-6
    c = Field(GRID, v).at(x, y)
    assert v.min() - 1e-22 <= c <= v.max() + 1e-22
