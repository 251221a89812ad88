"""The run's field figures draw each field reduced to the pixels of its axes (issue 19): the same
picture as drawing the whole field, the same level contours on top, at most one pixel per cell."""

from __future__ import annotations

import numpy as np
import pytest

from nbtrack.grid import Grid
from nbtrack.plots import mission

LEVELS = (1e-7, 1e-6, 1e-5)
FLOOR = -12.0


def _plume(n: int, seed: int) -> tuple[Grid, np.ndarray]:
    """A seeded log10 field on an n x n grid with all three level classes and fine structure."""
    rng = np.random.default_rng(seed)
    grid = Grid(-2000.0, -1500.0, 5000.0 / n, n, n)
    x, y = np.meshgrid(grid.x, grid.y)
    cx, cy = rng.uniform(-500, 500, 2)
    field = -4.5 - ((x - grid.x0 - cx - 2500) ** 2 + 3 * (y - grid.y0 - cy - 2500) ** 2) / 1.2e6
    field += 0.3 * np.sin(x / rng.uniform(80, 120)) * np.cos(y / rng.uniform(80, 120))
    field[rng.random(field.shape) < 0.01] = FLOOR  # cells at the floor: masked in the picture
    return grid, field


def _axes(width_in=3.2, height_in=2.8):
    fig, ax = mission.plt.subplots(figsize=(width_in, height_in))
    mission._place([ax], mission.SNAPSHOT_AXES)
    return fig, ax


def _pixels(fig) -> np.ndarray:
    fig.set_dpi(mission.DPI)
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).astype(int)


@pytest.mark.parametrize("seed", [1, 2])
def test_reduced_image_has_the_axes_pixels_and_each_pixel_the_cell_under_its_centre(seed):
    grid, field = _plume(600, seed)
    fig, ax = _axes()
    im = mission.draw_field(ax, grid, field, FLOOR, LEVELS, dpi=mission.DPI)
    (cx, _), (cy, _) = mission.image_pixels(ax, mission.DPI)
    window = ax.get_window_extent(fig.canvas.get_renderer())  # at the figure's dpi
    scale = mission.DPI / fig.dpi
    image = im.get_array()
    assert image.shape == (len(cy), len(cx))
    assert abs(len(cx) - window.width * scale) <= 1 and abs(len(cy) - window.height * scale) <= 1
    assert image.shape[0] < field.shape[0] and image.shape[1] < field.shape[1]
    # Each pixel shows the cell under its centre (to Agg's 1/256 of a cell at a cell edge), so its
    # level class is that place's class.
    left, right, bottom, top = im.get_extent()
    px = left + (np.arange(image.shape[1]) + 0.5) * (right - left) / image.shape[1]
    py = bottom + (np.arange(image.shape[0]) + 0.5) * (top - bottom) / image.shape[0]
    ux, uy = (px * 1000 - grid.xmin) / grid.dx, (py * 1000 - grid.ymin) / grid.dx
    near = [(np.floor(u - 1 / 256).astype(int), np.floor(u + 1 / 256).astype(int)) for u in (ux, uy)]
    (xlo, xhi), (ylo, yhi) = near
    shown = image.data
    assert np.all((shown == field[np.ix_(ylo, xlo)]) | (shown == field[np.ix_(ylo, xhi)])
                  | (shown == field[np.ix_(yhi, xlo)]) | (shown == field[np.ix_(yhi, xhi)]))
    exact = np.ix_(ylo == yhi, xlo == xhi)
    assert np.array_equal(shown[exact], field[np.ix_(ylo, xlo)][exact])
    assert np.count_nonzero(xlo == xhi) > 0.9 * len(xlo)
    classes = np.digitize(shown, np.log10(LEVELS))
    assert set(np.unique(classes)) == {0, 1, 2, 3}
    # The reduced image covers the grid's extent to within a pixel.
    pixel_km = (grid.xmax - grid.xmin) / 1000 / window.width / scale
    for got, want in zip(im.get_extent(), [e / 1000 for e in grid.extent]):
        assert abs(got - want) <= pixel_km
    mission.plt.close(fig)


@pytest.mark.parametrize("seed", [1, 2])
def test_reduced_drawing_is_the_same_picture_with_the_same_contours(seed):
    grid, field = _plume(600, seed)
    drawn = {}
    for dpi in (None, mission.DPI):  # the whole field, then reduced
        fig, ax = _axes()
        mission.draw_field(ax, grid, field, FLOOR, LEVELS, dpi=dpi)
        mission.draw_true_contours(ax, grid, field - 0.2, LEVELS)
        lines = [[p.vertices.copy() for p in c.get_paths()] for c in ax.collections]
        drawn[dpi] = (_pixels(fig), lines)
        mission.plt.close(fig)
    (whole, lines_whole), (red, lines_red) = drawn[None], drawn[mission.DPI]
    assert len(lines_whole) == len(lines_red) == 2
    for a, b in zip(lines_whole, lines_red):
        assert len(a) == len(b) == len(LEVELS)
        assert all(np.array_equal(u, v) for u, v in zip(a, b))
    diff = np.abs(whole - red).max(axis=-1) > 0
    # The same picture: where a pixel centre falls on a cell edge (to Agg's precision), a row or
    # column of pixels may show the neighbouring cell; nowhere else does a pixel differ.
    rows = np.argsort(np.count_nonzero(diff, axis=1))[-2:]
    columns = np.argsort(np.count_nonzero(diff, axis=0))[-2:]
    diff[rows, :] = False
    diff[:, columns] = False
    assert not diff.any(), f"{np.count_nonzero(diff)} pixels differ off two rows and two columns"


def test_a_coarse_field_is_drawn_whole():
    grid, field = _plume(60, 3)
    fig, ax = _axes()
    im = mission.draw_field(ax, grid, field, FLOOR, LEVELS, dpi=mission.DPI)
    assert np.array_equal(im.get_array().data, field)
    assert list(im.get_extent()) == [e / 1000 for e in grid.extent]
    mission.plt.close(fig)


def test_shared_centres_are_the_meshgrid_of_the_cell_centres():
    grid, _ = _plume(50, 4)
    x, y = mission.centres_km(grid)
    assert x.shape == y.shape == grid.shape
    assert np.array_equal(x[0], grid.x / 1000) and np.array_equal(y[:, 0], grid.y / 1000)
