"""Metrics on hand-made fields with known answers."""

import numpy as np
import pytest

from nbtrack import metrics
from nbtrack.grid import Grid

GRID = Grid.from_extent(0, 2000, 0, 2000, 10.0)
CENTRE = np.array([1000.0, 1000.0])


def disc_field(radius: float) -> np.ndarray:
    """log10 field equal to -6 on the circle of ``radius`` m, decreasing outward."""
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    r = np.hypot(xx - CENTRE[0], yy - CENTRE[1])
    return -6.0 - (r - radius) / 1000.0


def test_disc_scores_match_closed_form():
    truth, estimate = disc_field(400.0), disc_field(450.0)
    s = metrics.level_scores(estimate, truth, GRID, 1e-6, np.empty((0, 2)), np.array([-6.0, -7.0]))
    assert s.f1 == pytest.approx(2 * 400**2 / (400**2 + 450**2), abs=0.01)
    assert s.iou == pytest.approx(400**2 / 450**2, abs=0.01)
    assert s.contour_mean_m == pytest.approx(50.0, abs=2.0)
    assert s.hausdorff_m == pytest.approx(50.0, abs=3.0)
    assert s.on_level_share == 0.5
    assert s.coverage == 0.0


def test_identical_fields_are_perfect():
    truth = disc_field(300.0)
    s = metrics.level_scores(truth, truth, GRID, 1e-6, np.empty((0, 2)), np.array([]))
    assert (s.f1, s.iou, s.contour_mean_m, s.hausdorff_m) == (1.0, 1.0, 0.0, 0.0)
    assert np.isnan(s.on_level_share)


def test_missing_contour_is_infinite_distance():
    truth = disc_field(300.0)
    empty = np.full(GRID.shape, -12.0)
    s = metrics.level_scores(empty, truth, GRID, 1e-6, np.empty((0, 2)), np.array([]))
    assert s.f1 == 0.0 and s.contour_mean_m == float("inf")


def test_coverage_of_half_the_contour():
    truth = disc_field(400.0)
    ang = np.linspace(0, np.pi, 400)  # samples on the upper half of the circle
    xy = CENTRE + 400 * np.column_stack([np.cos(ang), np.sin(ang)])
    s = metrics.level_scores(truth, truth, GRID, 1e-6, xy, np.array([]))
    assert s.coverage == pytest.approx(0.5 + 2 * np.arcsin(25 / 400) / np.pi, abs=0.02)


def test_reconstruction_is_exact_for_a_plane_inside_the_hull_and_floor_outside():
    rng = np.random.default_rng(0)
    x, y = rng.uniform(500, 1500, 200), rng.uniform(500, 1500, 200)
    x = np.concatenate([x, [500, 1500, 500, 1500]])
    y = np.concatenate([y, [500, 500, 1500, 1500]])
    plane = lambda x, y: -8.0 + 0.001 * x - 0.0005 * y  # noqa: E731
    rec = metrics.reconstruct(x, y, plane(x, y), GRID, -12.0)
    xx, yy = np.meshgrid(GRID.x, GRID.y)
    inside = (xx > 500) & (xx < 1500) & (yy > 500) & (yy < 1500)
    np.testing.assert_allclose(rec[inside], plane(xx, yy)[inside], atol=1e-9)
    assert np.all(rec[(xx < 490) | (yy > 1510)] == -12.0)


def test_reconstruction_with_too_few_or_collinear_samples_is_floor():
    assert np.all(metrics.reconstruct([1, 2], [1, 2], [0, 0], GRID, -12.0) == -12.0)
    line = np.linspace(0, 1000, 10)
    assert np.all(metrics.reconstruct(line, line, line * 0, GRID, -12.0) == -12.0)


def test_team_geometry_connectivity_and_distances():
    # three vehicles in a line 3500 m apart: chain connected at 4000 m range, ends 7000 apart
    pos = np.array([[[0, 0], [3500, 0], [7000, 0]], [[0, 0], [100, 0], [200, 0]]], dtype=float)
    g = metrics.team_geometry(pos, comm_range=4000, d_com=3000)
    assert g.connectivity_share == 1.0
    assert g.within_dcom_share == 0.5
    assert g.min_pair_distance_m == 100.0
    assert g.max_pair_distance_m == 7000.0
    assert not metrics.is_connected(np.array([[0, 0], [5000, 0.0]]), 4000)


def test_min_distance_between_steps_sees_a_crossing():
    # two vehicles swap places within one step: at the steps they are 20 m apart, midway 0 m
    p0 = np.array([[0.0, 0.0], [20.0, 0.0]])
    v0 = np.array([[20.0, 0.0], [-20.0, 0.0]])
    d = metrics.min_distance_between_steps(p0, v0, np.zeros((2, 2)), 1.0)
    assert d == pytest.approx(0.0, abs=1e-9)
