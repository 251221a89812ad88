"""Issue 4: the local-linear estimate, the crossing score and the tracking samplers."""

import math

import numpy as np
import pytest

from nbtrack import metrics
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import ProbabilisticMap, Window
from nbtrack.mapping.gradient import GradientStats, LocalLinearEstimator
from nbtrack.plume import Field
from nbtrack.config import Sampling
from nbtrack.sampling import SAMPLERS, TeamContext, bind_team, make_sampler
from nbtrack.sim.harness import HarnessConfig, fly, fly_team
from nbtrack.sampling.track import CrossingScore, Spread, crossing_distance, kalman_gain

GRID = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
POS = (505.0, 505.0)  # centre of cell (50, 50)
LEVEL = 1e-7
SLOPE = 0.004  # log10 units per m


def planar(x, y):
    """log10 c of a plane rising along +x (and a little along +y); the level -7 at x = 505 - 5y/4..."""
    return -7.0 + SLOPE * (np.asarray(x) - 505.0) + 0.001 * (np.asarray(y) - 505.0)


def planar_map(points, t=0.0, vehicle=0, m=None):
    """A map holding noise-free samples of :func:`planar` at ``points`` (taken at time ``t`` s)."""
    m = m if m is not None else ProbabilisticMap(GRID, vehicle, sigma2=1e-4, estimator=LocalLinearEstimator(10.0))
    for x, y in points:
        m.record(t, x, y, float(planar(x, y)))
    return m


def cells(*xy):
    return [(5.0 + 10 * round((x - 5) / 10), 5.0 + 10 * round((y - 5) / 10)) for x, y in xy]


def test_local_linear_estimate_recovers_a_plane_and_points_up_the_gradient():
    pts = cells(*[(505 + dx, 505 + dy) for dx in (-40, 0, 40) for dy in (-40, 0, 40)])
    m = planar_map(pts)
    w = Window.around(GRID, *POS, 90.0)
    s = m.stats(w)
    assert isinstance(s, GradientStats)
    xs, ys = GRID.x[w.ix0:w.ix1], GRID.y[w.iy0:w.iy1]
    truth = planar(xs[None, :], ys[:, None])
    # the ridge shrinks the slope a little (<= 15 % with samples +-40 m apart); 50 m beyond them, close
    assert np.allclose(s.mean[4:15, 4:15], truth[4:15, 4:15], atol=0.05)
    assert np.allclose(s.mean, truth, atol=0.15)
    assert np.all(s.grad_x[4:15, 4:15] > 0.85 * SLOPE) and np.all(s.grad_x <= SLOPE * 1.01)
    assert np.allclose(s.grad_y[4:15, 4:15], 0.001, rtol=0.2)
    assert np.all(np.isfinite(s.var)) and np.all(s.var > 0)


def test_estimate_without_samples_is_the_prior_and_one_sample_has_no_slope():
    m = ProbabilisticMap(GRID, sigma2=1e-4, estimator=LocalLinearEstimator(10.0))
    w = Window.around(GRID, *POS, 90.0)
    s = m.stats(w)
    assert np.all(s.mean == m.prior_mean) and np.all(np.isinf(s.var)) and np.all(s.grad_x == 0)
    m.record(0.0, *POS, -7.0)
    s = m.stats(w)
    assert np.allclose(s.mean, -7.0) and np.allclose(s.grad_x, 0) and np.allclose(s.grad_y, 0)
    far = m.stats(Window.around(GRID, 905.0, 905.0, 50.0))  # beyond the 150 m reach
    assert np.all(np.isinf(far.var))


def test_forgetting_regrows_the_uncertainty_of_old_samples():
    est = LocalLinearEstimator(10.0, tau_s=600.0)
    m = ProbabilisticMap(GRID, sigma2=1e-4, estimator=est)
    m.record(0.0, 305.0, 505.0, -7.0)       # old sample on the left
    m.record(1800.0, 705.0, 505.0, -7.0)    # fresh one on the right
    s = m.stats(Window(50, 51, 0, 100))
    old, new = s.precision[0, 30], s.precision[0, 70]
    assert old == pytest.approx(new * math.exp(-3.0))
    gain = kalman_gain(s.precision, 1e-4)
    assert gain[0, 30] > 0.9 > 0.5 == pytest.approx(gain[0, 70])
    with pytest.raises(InputError):
        LocalLinearEstimator(10.0, tau_s=0.0)


def test_crossing_distance_is_the_distance_to_the_estimated_contour():
    pts = cells(*[(505 + dx, 505 + dy) for dx in (-40, 0, 40) for dy in (-40, 0, 40)])
    s = planar_map(pts).stats(Window.around(GRID, *POS, 90.0))
    d = crossing_distance(s, -7.0, 3e-4)
    xs, ys = GRID.x[s.window.ix0:s.window.ix1], GRID.y[s.window.iy0:s.window.iy1]
    true = np.abs(planar(xs[None, :], ys[:, None]) + 7.0) / math.hypot(SLOPE, 0.001)
    assert np.allclose(d[4:15, 4:15], true[4:15, 4:15], atol=5.0)


def test_stage1_prefers_unsampled_cells_near_the_contour():
    """Samples on both sides of the contour (x ~ 505) and along it below y = 505: the candidates lie on
    the contour, ahead (y > 505), where no sample has been taken yet."""
    pts = cells(*[(x, y) for x in (445, 505, 565) for y in (385, 445, 505)])
    m = planar_map(pts)
    sampler = make_sampler("track")
    prop = sampler.select(m, POS, LEVEL, np.random.default_rng(0))
    w = prop.stats.window
    cy, cx = np.divmod(prop.candidates, w.shape[1])
    x = GRID.x[w.ix0 + cx]
    y = GRID.y[w.iy0 + cy]
    contour_x = 505.0 - 0.25 * (y - 505.0)   # where planar(x, y) = -7
    assert np.all(np.abs(x - contour_x) <= 30.0)
    assert np.all(y > 545.0)
    assert abs(float(planar(prop.x, prop.y)) + 7.0) <= 0.1


def test_paper_stage1_on_the_same_map_does_not_prefer_the_contour():
    pts = cells(*[(x, y) for x in (445, 505, 565) for y in (385, 445, 505)])
    prop = make_sampler("linear").select(planar_map(pts), POS, LEVEL, np.random.default_rng(0))
    w = prop.stats.window
    cy, cx = np.divmod(prop.candidates, w.shape[1])
    contour_x = 505.0 - 0.25 * (GRID.y[w.iy0 + cy] - 505.0)
    assert np.any(np.abs(GRID.x[w.ix0 + cx] - contour_x) > 30.0)


def test_teammates_fresh_samples_send_the_vehicle_the_other_way():
    """A stretch of contour just sampled by vehicle 1 (to the north) makes vehicle 0 go south."""
    m = planar_map(cells((445, 505), (505, 505), (565, 505)))
    mate = planar_map(cells(*[(505 - 0.25 * dy, 505 + dy) for dy in (40, 80, 120)]), vehicle=1, t=10.0)
    m.merge(mate)
    votes = [make_sampler("track").propose(m, POS, LEVEL, np.random.default_rng(s))[1] for s in range(5)]
    assert all(y < 505.0 for y in votes)


def test_search_mode_heads_for_the_work_area_centre():
    m = ProbabilisticMap(GRID, sigma2=1e-4, estimator=LocalLinearEstimator(10.0))
    m.record(0.0, 105.0, 105.0, -12.0)   # floor: nothing known about the plume
    x, y = make_sampler("track").propose(m, (105.0, 105.0), LEVEL, np.random.default_rng(0))
    assert x > 150.0 and y > 150.0


def circle_field(radius=250.0):
    """A round plume: log10 c = -5 at the centre, the level 1e-7 on a circle of ``radius`` m."""
    g = Grid.from_extent(0.0, 1500.0, 0.0, 1500.0, 10.0)
    xx, yy = np.meshgrid(g.x, g.y)
    r = np.hypot(xx - 750.0, yy - 750.0)
    return Field(g, 10.0 ** (-5.0 - 2.0 * (r / radius) ** 2), "test circle")


def test_track_holds_and_circles_a_small_contour():
    field = circle_field()
    config = HarnessConfig(hours=0.5, samplers=("track",))
    f = fly(field, make_sampler("track"), LEVEL, (1000.0, 750.0), 0, config, "on")
    assert f.on_level[40:].mean() >= 0.9  # after ~40 samples learning the (steep: +-16 m band) slope
    contour = metrics.contour_points(field.log10(), field.grid, -7.0, 10.0)
    assert metrics.coverage(contour, f.sample_xy[40:]) >= 0.95  # all round the circle, not one side


def test_registry_names_and_paper_unchanged():
    tracking = ("linear", "linear-straddle", "track-noage", "track-gain", "track", "track-nospread",
                "track-noapproach")
    assert set(tracking) <= set(SAMPLERS)
    for name in tracking:
        assert make_sampler(name).name == name
    assert make_sampler("paper").estimator_for(ProbabilisticMap(GRID)).__class__.__name__ == "ImpactAreaEstimator"
    assert isinstance(CrossingScore(1e-4), CrossingScore)
    assert Sampling() == Sampling()


def test_freshness_is_the_latest_visit_not_the_count():
    est = LocalLinearEstimator(10.0, tau_s=600.0)
    m = ProbabilisticMap(GRID, sigma2=1e-4, estimator=est)
    for k in range(5):
        m.record(0.0 + k, 305.0, 505.0, -7.0)   # visited five times, long ago
    m.record(1800.0, 705.0, 505.0, -7.0)        # once, just now
    s = m.stats(Window(50, 51, 0, 100))
    assert s.freshness[0, 70] == pytest.approx(1.0)
    assert s.freshness[0, 30] == pytest.approx(math.exp(-(1800.0 - 4.0) / 600.0))
    assert s.precision[0, 30] > s.precision[0, 70] * math.exp(-3.0) * 4  # the gain counts all five


def test_samples_in_one_cell_are_summed_exactly():
    pts = cells((445, 505), (505, 505), (565, 565))
    a, b = planar_map(pts), planar_map(pts)
    a.record(1.0, 505.0, 505.0, -7.1)
    a.record(2.0, 505.0, 505.0, -6.9)
    b.record(1.0, 505.0, 505.0, -7.0)
    b.record(2.0, 505.0, 505.0, -7.0)
    w = Window.around(GRID, *POS, 90.0)
    sa, sb = a.stats(w), b.stats(w)
    assert np.allclose(sa.mean, sb.mean) and np.allclose(sa.grad_x, sb.grad_x) and np.allclose(sa.precision, sb.precision)


def team_on_contour(mate_level: float, mate_t: float = 10.0, me: int = 1):
    """Vehicle ``me`` at POS on the contour, its samples symmetric along it (no way preferred), and
    the newest sample of its teammate (the other of vehicles 0, 1; assigned ``mate_level``) 200 m
    north on the contour: beyond the freshness kernel's reach of the action area, inside the
    repulsion's."""
    mate = 1 - me
    m = planar_map(cells(*[(505 - 0.25 * dy + dx, 505 + dy) for dy in (-40, 0, 40) for dx in (-60, 0, 60)]),
                   t=10.0, vehicle=me)
    m.merge(planar_map(cells((455.0, 705.0)), vehicle=mate, t=mate_t))
    levels = [LEVEL, LEVEL]
    levels[mate] = mate_level
    return m, TeamContext(me, 2, GRID, levels=tuple(levels))


def proposals(name, mate_level, mate_t=10.0, seeds=range(8), me=1):
    out = []
    for s in seeds:
        m, team = team_on_contour(mate_level, mate_t, me)
        out.append(bind_team(make_sampler(name), team).propose(m, POS, LEVEL, np.random.default_rng(s)))
    return np.array(out)


def test_a_teammate_on_the_same_level_repels_along_the_contour():
    assert np.all(proposals("track", LEVEL)[:, 1] < 505.0)  # all away from the teammate
    assert np.any(proposals("track-nospread", LEVEL)[:, 1] > 505.0)  # sharing alone: not so
    # a teammate on another level, or one last seen long ago (out of range: where it is now is
    # unknown), changes nothing
    for level, t in ((1e-6, 10.0), (LEVEL, -400.0)):
        assert np.array_equal(proposals("track", level, t), proposals("track-nospread", level, t))
    assert np.all(proposals("track", LEVEL, me=0)[:, 1] < 505.0)  # the same for vehicle 0


def test_of_two_vehicles_in_one_spot_only_the_higher_index_yields():
    """Same newest sample cell, one shared map: mirror-image penalties would keep the pair
    together, so only vehicle 1 is repelled."""
    spread = Spread()
    m = planar_map(cells((505.0, 505.0)), t=10.0, vehicle=0)
    m.merge(planar_map(cells((505.0, 505.0)), t=10.0, vehicle=1))
    levels = (LEVEL, LEVEL)
    assert spread.mates(m, TeamContext(0, 2, GRID, levels=levels), math.log10(LEVEL)).size == 0
    assert spread.mates(m, TeamContext(1, 2, GRID, levels=levels), math.log10(LEVEL)).tolist() == [[505.0, 505.0]]


def test_spread_penalty_is_largest_next_to_the_teammate_and_validated():
    spread = Spread(radius_m=300.0, weight=8.0, close_radius_m=50.0, close_weight=30.0)
    w = Window.around(GRID, 505.0, 505.0, 90.0)
    pen = spread.penalty(ProbabilisticMap(GRID), w, np.array([[505.0, 505.0]]))
    assert pen.shape == w.shape
    assert pen.min() == pytest.approx(-38.0)  # the teammate's own cell: both parts whole
    d = 90.0 * math.sqrt(2)  # the window's corner
    assert pen[0, 0] == pytest.approx(-8.0 * math.exp(-d / 300.0) - 30.0 * math.exp(-d / 50.0))
    far = Spread(close_weight=0.0).penalty(ProbabilisticMap(GRID), w, np.array([[505.0, 505.0]]))
    assert far.min() == pytest.approx(-8.0)  # without the short-range part
    with pytest.raises(InputError, match="spread.radius_m"):
        Spread(radius_m=0.0)
    with pytest.raises(InputError, match="spread.close_weight"):
        Spread(close_weight=-1.0)


def test_two_vehicles_on_one_small_contour_keep_apart():
    """Two vehicles started 20 m apart on the circle's contour: with the repulsion they spend the
    flight far apart (the circle is 500 m across); sharing alone lets them fly as a pack."""
    field = circle_field()
    config = HarnessConfig(hours=0.25)
    starts = [(1000.0, 750.0), (1000.0, 770.0)]
    apart = fly_team(field, "track", LEVEL, starts, 0, config).nearest_m[600:]
    pack = fly_team(field, "track-nospread", LEVEL, starts, 0, config).nearest_m[600:]
    assert np.median(apart) >= 250.0
    assert np.median(pack) < np.median(apart)


def test_approach_mode_climbs_the_slope_when_the_level_is_out_of_reach():
    """Level 1e-5 two decades above the plane at POS: no crossing in the action area, so stage 1
    ranks by value -- the candidates are uphill (+x), none where the vehicle just sampled."""
    pts = cells(*[(x, y) for x in (445, 505, 565) for y in (445, 505, 565)])
    m = planar_map(pts)
    prop = make_sampler("track").select(m, POS, 1e-5, np.random.default_rng(0))
    w = prop.stats.window
    cy, cx = np.divmod(prop.candidates, w.shape[1])
    assert np.all(GRID.x[w.ix0 + cx] > 505.0 + 20.0)
    assert prop.x > 525.0 and (prop.x, prop.y) not in pts
    # the crossing score alone (no approach mode) ranks by the noise of delta = gap / |g| instead
    old = make_sampler("track-noapproach").select(m, POS, 1e-5, np.random.default_rng(0))
    assert not np.array_equal(np.sort(old.candidates), np.sort(prop.candidates))
