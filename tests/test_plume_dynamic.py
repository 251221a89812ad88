"""Fields in time (issue 16): FramedField's interpolation, hold, laziness and the static protocol."""

import numpy as np
import pytest

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.plume import Field, FramedField, ListFrames, PlumeField, at_time, default_plume, span_warning

GRID = Grid(0.0, 0.0, 10.0, 6, 5)


def _frames(n=3, seed=0):
    rng = np.random.default_rng(seed)
    return [10.0 ** rng.uniform(-9, -5, GRID.shape) for _ in range(n)]


def test_static_field_follows_the_protocol_and_ignores_time():
    f = default_plume()
    assert isinstance(f, PlumeField) and not f.is_dynamic and f.span is None
    assert f.frame(123.0) is f and at_time(f, 5.0) is f
    assert f.at(3000.0, 2500.0, 1e6) == f.at(3000.0, 2500.0)
    assert span_warning(f, 0.0, 1e9) is None


def test_frames_interpolate_log_linearly_and_are_exact_at_frame_times():
    frames = _frames()
    times = [0.0, 600.0, 1500.0]  # uneven
    ff = FramedField(GRID, times, ListFrames(frames))
    assert isinstance(ff, PlumeField) and ff.is_dynamic and ff.span == (0.0, 1500.0)
    np.testing.assert_array_equal(ff.frame(600.0).values, frames[1])
    w = (1000.0 - 600.0) / 900.0
    expected = 10.0 ** ((1 - w) * np.log10(frames[1]) + w * np.log10(frames[2]))
    np.testing.assert_allclose(ff.frame(1000.0).values, expected, rtol=1e-12)
    # a point query equals the whole frame's bilinear query, at any mix of points and times
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-5, 65, 40), rng.uniform(-5, 55, 40)
    t = rng.uniform(-100, 1700, 40)
    direct = ff.at(x, y, t)
    via_frames = np.array([ff.frame(ti).at(xi, yi) for xi, yi, ti in zip(x, y, t)])
    np.testing.assert_allclose(direct, via_frames, rtol=1e-12)


def test_held_outside_the_span_with_a_warning():
    frames = _frames()
    ff = FramedField(GRID, [100.0, 200.0, 300.0], ListFrames(frames))
    np.testing.assert_array_equal(ff.frame(-50.0).values, frames[0])
    np.testing.assert_array_equal(ff.frame(1e6).values, frames[2])
    assert ff.at(20.0, 20.0, 1e6) == ff.frame(300.0).at(20.0, 20.0)
    assert span_warning(ff, 150.0, 250.0) is None
    msg = span_warning(ff, 150.0, 400.0)
    assert msg and "held at its first/last frame" in msg


def test_zero_frames_blend_to_zero_and_a_decay_is_followed_exactly():
    zero = np.zeros(GRID.shape)
    ff = FramedField(GRID, [0.0, 1.0], ListFrames([zero, zero]))
    assert ff.frame(0.5).max == 0.0
    # c(t) = c0 * 10^(-t/100) is linear in log10: interpolation is exact
    c0 = np.full(GRID.shape, 1e-5)
    ff = FramedField(GRID, [0.0, 100.0], ListFrames([c0, c0 / 10]))
    np.testing.assert_allclose(ff.at(25.0, 25.0, 30.0), 1e-5 * 10 ** -0.3, rtol=1e-12)


@pytest.mark.parametrize("times", [[0.0, 0.0, 1.0], [0.0, 2.0, 1.0], [0.0, np.nan, 1.0]])
def test_times_must_increase(times):
    with pytest.raises(InputError, match="time"):
        FramedField(GRID, times, ListFrames(_frames()))


def test_at_most_resident_frames_are_held():
    class Counting(ListFrames):
        def __init__(self, frames):
            super().__init__(frames)
            self.loaded = []

        def load(self, i):
            self.loaded.append(i)
            return super().load(i)

    src = Counting(_frames(10))
    ff = FramedField(GRID, np.arange(10) * 60.0, src, resident=3)
    for t in np.arange(0.0, 540.0, 7.0):  # a mission sweeping through the series in order
        ff.at(25.0, 25.0, t)
        assert len(ff._cache) <= 3
    assert src.loaded == list(range(10))  # each frame read once, in order
