"""The Gaussian plume generator and the embedded default plume (SPEC decision 10)."""

import numpy as np
import pytest
from scipy.integrate import trapezoid

from nbtrack.errors import InputError
from nbtrack.plume import (DEFAULT_GRID, DEFAULT_PLUME, DEFAULT_START, DEFAULT_START_AREA,
                           PAPER_LEVELS, GaussianPlume, briggs_sigmas, default_plume,
                           gaussian_plume, start_positions)


@pytest.fixture(scope="module")
def field():
    return default_plume()


# --- dispersion coefficients and the plume formula, against hand-computed values --------
@pytest.mark.parametrize("cls, s, sy, sz", [
    ("A", 800.0, 169.35608, 160.0),      # 0.22*800/sqrt(1.08), 0.20*800
    ("B", 1000.0, 152.55401, 120.0),     # 0.16*1000/sqrt(1.1), 0.12*1000
    ("D", 2000.0, 146.05935, 60.0),      # 0.08*2000/sqrt(1.2), 0.06*2000/sqrt(4)
    ("E", 3000.0, 157.87044, 47.368421),  # 0.06*3000/sqrt(1.3), 0.03*3000/1.9
    ("F", 500.0, 19.518001, 6.9565217),   # 0.04*500/sqrt(1.05), 0.016*500/1.15
])
def test_briggs_rural_sigmas(cls, s, sy, sz):
    got_y, got_z = briggs_sigmas(s, cls)
    assert got_y == pytest.approx(sy, rel=1e-6)
    assert got_z == pytest.approx(sz, rel=1e-6)


def test_centreline_and_off_axis_class_b_ground_source():
    kw = dict(strength=1.0, wind_speed=3.0, source_height=0.0, stability="B")
    # Q / (pi u sy sz) with sy = 152.554 m, sz = 120 m (ground source, receptor at ground)
    assert gaussian_plume(1000.0, 0.0, 0.0, **kw) == pytest.approx(5.7959414e-06, rel=1e-6)
    # one sigma_y off the axis: times exp(-1/2)
    assert gaussian_plume(1000.0, 152.55401, 0.0, **kw) == pytest.approx(3.5154162e-06, rel=1e-6)
    assert gaussian_plume(1000.0, -152.55401, 0.0, **kw) == pytest.approx(3.5154162e-06, rel=1e-6)


def test_ground_level_elevated_source_class_d():
    # Q=1, u=5, H=10: Q / (pi u sy sz) exp(-H^2 / (2 sz^2)), sy = 146.059 m, sz = 60 m
    c = gaussian_plume(2000.0, 0.0, 0.0, strength=1.0, wind_speed=5.0, source_height=10.0,
                       stability="D")
    assert c == pytest.approx(7.1641991e-06, rel=1e-6)


def test_reflection_term_class_f():
    # receptor at z=5 m, source at H=10 m, s=500 m: sy = 19.518 m, sz = 6.9565 m;
    # direct term exp(-25/(2 sz^2)) = 0.77236, image term exp(-225/(2 sz^2)) = 0.097812
    kw = dict(strength=2.0, wind_speed=2.0, source_height=10.0, stability="f")
    c = gaussian_plume(500.0, 0.0, 5.0, **kw)
    assert c == pytest.approx(1.0199978e-03, rel=1e-6)
    direct = 2.0 / (2 * np.pi * 2.0 * 19.518001 * 6.9565217) * 0.77236288
    assert c / direct == pytest.approx(1 + 0.097812096 / 0.77236288, rel=1e-6)


def test_upwind_is_zero_and_arrays_broadcast():
    c = gaussian_plume(np.array([-100.0, 0.0, 100.0]), 0.0, 0.0, strength=1.0, wind_speed=3.0,
                       source_height=10.0, stability="B")
    assert c.shape == (3,)
    assert c[0] == 0.0 and c[1] == 0.0 and c[2] > 0


@pytest.mark.parametrize("cls", ["B", "D", "F"])
def test_crosswind_integrated_flux_is_q_over_u(cls):
    q, u, h, s = 1.5, 3.0, 10.0, 3000.0
    sy, sz = briggs_sigmas(s, cls)
    y = np.linspace(-8 * sy, 8 * sy, 801)
    z = np.linspace(0.0, h + 10 * sz, 1201)
    c = gaussian_plume(s, y[None, :], z[:, None], strength=q, wind_speed=u, source_height=h,
                       stability=cls)
    flux = trapezoid(trapezoid(c, y, axis=1), z)  # kg m-1: mass per metre of plume
    assert flux * u == pytest.approx(q, rel=2e-3)


def test_bad_stability_class():
    with pytest.raises(InputError, match="Pasquill"):
        briggs_sigmas(100.0, "G")


@pytest.mark.parametrize("change", [dict(wind_speed=0.0), dict(strength=-1.0),
                                    dict(source_height=np.nan), dict(turn_rate=400.0)])
def test_bad_plume_parameters(change):
    with pytest.raises(InputError):
        GaussianPlume(**change)


# --- curved centreline -------------------------------------------------------------------
def test_straight_plume_coordinates():
    p = GaussianPlume(source_x=0.0, source_y=0.0, wind_direction=270.0, turn_rate=0.0)
    s, n = p.plume_coordinates(np.array([100.0, 100.0, -50.0]), np.array([0.0, 20.0, -5.0]))
    np.testing.assert_allclose(s, [100.0, 100.0, -50.0])
    np.testing.assert_allclose(n, [0.0, 20.0, -5.0])  # wind from the west: +y is left


@pytest.mark.parametrize("rate", [4.0, -6.0])
def test_curved_centreline_is_an_arc(rate):
    p = GaussianPlume(source_x=0.0, source_y=0.0, wind_direction=270.0, turn_rate=rate)
    kappa = np.deg2rad(rate) / 1000.0
    arc = np.linspace(10.0, 8000.0, 50)
    # the arc leaving along +x and turning left (kappa > 0) or right (kappa < 0)
    x, y = np.sin(kappa * arc) / kappa, (1 - np.cos(kappa * arc)) / kappa
    s, n = p.plume_coordinates(x, y)
    np.testing.assert_allclose(s, arc, rtol=1e-9)
    np.testing.assert_allclose(n, 0.0, atol=1e-6)
    # a point 50 m to the left of the arc
    left = np.array([-np.sin(kappa * arc), np.cos(kappa * arc)])
    s2, n2 = p.plume_coordinates(x + 50 * left[0], y + 50 * left[1])
    np.testing.assert_allclose(n2, 50.0, rtol=1e-9)
    np.testing.assert_allclose(s2, arc, rtol=1e-9)


def test_concentration_peaks_on_the_curved_centreline():
    p = GaussianPlume(source_x=0.0, source_y=0.0, wind_direction=270.0, turn_rate=5.0)
    kappa = np.deg2rad(5.0) / 1000.0
    arc = 4000.0
    cx, cy = np.sin(kappa * arc) / kappa, (1 - np.cos(kappa * arc)) / kappa
    normal = np.array([-np.sin(kappa * arc), np.cos(kappa * arc)])
    off = np.linspace(-500.0, 500.0, 101)
    c = p.concentration(cx + off * normal[0], cy + off * normal[1])
    assert off[np.argmax(c)] == 0.0
    np.testing.assert_allclose(c, c[::-1], rtol=1e-9)  # symmetric about the centreline


# --- the embedded default -----------------------------------------------------------------
def test_default_grid_is_the_papers_area(field):
    assert field.grid == DEFAULT_GRID
    assert field.grid.shape == (1000, 1000) and field.grid.dx == 10.0
    assert field.grid.extent == (0.0, 10_000.0, 0.0, 10_000.0)
    assert field.units == "kg m-3"
    assert "class B" in field.description
    assert DEFAULT_PLUME.stability == "B" and DEFAULT_PLUME.wind_speed == 3.0


@pytest.mark.parametrize("level", PAPER_LEVELS)
def test_default_levels_are_closed_contours_clear_of_the_border(field, level):
    r = field.level_region(level)
    assert r.closed, r
    assert r.margin >= 500.0, r


def test_default_high_level_region_is_wide_enough(field):
    assert field.level_region(1e-5).width >= 200.0


def test_default_start_area_is_clean(field):
    xmin, xmax, ymin, ymax = DEFAULT_START_AREA
    g = field.grid
    inside = ((g.x[None, :] >= xmin) & (g.x[None, :] <= xmax)
              & (g.y[:, None] >= ymin) & (g.y[:, None] <= ymax))
    assert inside.sum() > 100
    assert field.values[inside].max() < 1e-8
    assert DEFAULT_START.shape == (3, 2)
    assert np.all(field.at(DEFAULT_START[:, 0], DEFAULT_START[:, 1]) < 1e-8)


def test_start_positions_fit_the_area_and_are_apart():
    pos = start_positions(24)
    xmin, xmax, ymin, ymax = DEFAULT_START_AREA
    assert pos.shape == (24, 2)
    assert np.all((pos[:, 0] >= xmin) & (pos[:, 0] <= xmax) & (pos[:, 1] >= ymin) & (pos[:, 1] <= ymax))
    d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
    assert d[np.triu_indices(24, 1)].min() >= 100.0
    with pytest.raises(InputError):
        start_positions(37)
