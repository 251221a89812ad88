"""Issue 20: the climb (long steps up a wide plane fit while the level is far out of reach)."""

import math

import numpy as np
import pytest

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import ProbabilisticMap
from nbtrack.sampling import make_sampler
from nbtrack.sampling.track import Climb

GRID = Grid.from_extent(0.0, 2000.0, 0.0, 2000.0, 10.0)
POS = (1005.0, 1005.0)


def tail(x, y, base=-10.0):
    """A faint tail: log10 c rising 2e-4 decades per m along +x (``base`` at x = 1005 m)."""
    return base + 2e-4 * (np.asarray(x) - 1005.0)


def tail_map(points, base=-10.0):
    m = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    for t, (x, y) in enumerate(points):
        m.record(10.0 * t, x, y, float(tail(x, y, base)))
    return m


CLUSTER = [(1005.0 + dx, 1005.0 + dy) for dy in (-90, 0, 90) for dx in (-90, 0)] + [POS]  # last four not on a line


def heading(prop):
    return math.degrees(math.atan2(prop.y - POS[1], prop.x - POS[0])), math.hypot(prop.x - POS[0], prop.y - POS[1])


def test_far_below_the_level_the_step_is_long_and_uphill():
    prop = make_sampler("track-climb").select(tail_map(CLUSTER), POS, 1e-7, np.random.default_rng(0))
    angle, dist = heading(prop)
    assert abs(angle) <= Climb().zigzag_deg + 5.0  # up the slope (+x), give or take the zigzag
    assert 150.0 <= dist <= Climb().step_m + 15.0  # longer than the +-90 m action area allows
    # without the climb the step stays inside the action area
    old = make_sampler("track").select(tail_map(CLUSTER), POS, 1e-7, np.random.default_rng(0))
    assert max(abs(old.x - POS[0]), abs(old.y - POS[1])) <= 90.0


def test_far_above_the_level_it_descends():
    prop = make_sampler("track-climb").select(tail_map(CLUSTER, base=-5.0), POS, 1e-8, np.random.default_rng(0))
    angle, dist = heading(prop)
    assert abs(abs(angle) - 180.0) <= Climb().zigzag_deg + 5.0 and dist >= 150.0


def test_near_the_level_the_two_stages_decide_as_track():
    m = tail_map(CLUSTER, base=-7.2)  # 0.2 decade below 1e-7: within reach
    assert Climb().select(m, Climb().estimator(10.0), *POS, -7.0, make_sampler("track").params,
                          np.random.default_rng(0)) is None
    from nbtrack.sampling.track import CLIMB_APPROACH_M, make_track

    a = make_sampler("track-climb").select(m, POS, 1e-7, np.random.default_rng(3))
    b = make_track(make_sampler("track").params, approach_m=CLIMB_APPROACH_M).select(m, POS, 1e-7, np.random.default_rng(3))
    assert (a.x, a.y) == (b.x, b.y)


def test_momentum_keeps_the_direction_of_travel_uphill():
    """Flown north in a zigzag on a slope rising east: the step leans from east towards north."""
    m = tail_map([(1005.0 - (90 if k % 2 else 0), 1005.0 - 90 * k) for k in range(6, -1, -1)])
    params = make_sampler("track").params

    def angle(climb):
        return heading(climb.select(m, climb.estimator(10.0), *POS, -7.0, params, np.random.default_rng(0)))[0]

    assert abs(angle(Climb(momentum=0.0, zigzag_deg=0.0))) < 10.0  # the slope alone: east
    assert 30.0 <= angle(Climb(momentum=1.0, zigzag_deg=0.0)) <= 70.0  # with the travel north: in between


@pytest.mark.parametrize("kw", [{"step_m": 0.0}, {"zigzag_deg": 95.0}, {"momentum": -1.0}, {"memory": 0},
                                {"g_min": math.nan}, {"first_here": 1}])
def test_bad_climb_settings(kw):
    with pytest.raises(InputError, match="climb"):
        Climb(**kw)


def corner_map(extra: int):
    """Samples near the corner (0, 0) of a slope rising out across the bottom border and a little
    along it (+x): log10 c = -10 + 2e-4 (0.1 x - 0.995 y)."""
    m = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    pts = [(5.0 + dx, 5.0 + dy) for dx in (0, 90, 180) for dy in (0, 90, 180)][: 8 + extra] + [(5.0, 5.0)]
    for t, (x, y) in enumerate(pts):
        m.record(10.0 * t, x, y, -10.0 + 2e-4 * (0.1 * x - 0.995 * y))
    return m


@pytest.mark.parametrize("extra", [0, 1])  # both sides of the zigzag
def test_at_the_border_the_climb_follows_the_border_up_the_slope_not_into_the_corner(extra):
    climb, params = Climb(revisit_m=0.0), make_sampler("track").params  # the border rule alone (the pick lies
    # 41 m from an own sample of this artificial grid of samples: the revisit rule would hand over)
    prop = climb.select(corner_map(extra), climb.estimator(10.0), 5.0, 5.0, -7.0, params, np.random.default_rng(0))
    assert prop is not None and prop.x >= 140.0 and prop.y <= 80.0  # a full step along the border (east), +-zigzag


def test_where_the_slope_leaves_the_area_on_both_sides_the_climb_stops():
    from nbtrack.sampling.track import along_border

    assert along_border(GRID, 5.0, 5.0, -0.6, -0.8, 180.0) is None
    assert along_border(GRID, 5.0, 500.0, -0.6, 0.8, 180.0) == (0.0, 1.0)
    assert along_border(GRID, 500.0, 500.0, -0.6, 0.8, 180.0) == (-0.6, 0.8)


def test_the_first_familys_corner_plume_is_reached():
    """Plume 1051 of the first family: from (500, 500) m the tail's up-slope leads into the corner
    (0, 0), then along the bottom border. Clamping the aim into the area held the vehicle in the
    corner for the whole 2 h (on-level 0); following the border reaches 1e-7."""
    from nbtrack.plume import GaussianPlume
    from nbtrack.plume.gaussian import DEFAULT_GRID
    from nbtrack.sim.harness import HarnessConfig, fly

    plume = GaussianPlume(source_x=7636.746700770366, source_y=7022.6543245256735, source_height=21.346304203155075,
                          strength=0.5984028286925888, wind_speed=1.2220453785598513,
                          wind_direction=342.4872066799879, turn_rate=-5.274641234936951, stability="A")
    config = HarnessConfig(hours=1.0, samplers=("track",), levels=(1e-7,))
    f = fly(plume.field(DEFAULT_GRID), make_sampler("track-climb", config.sampling), 1e-7, (500.0, 500.0), 1051,
            config, "tail")
    assert f.on_level.any() and f.on_level.mean() >= 0.5


def test_the_first_sample_is_taken_where_the_vehicle_stands():
    params = make_sampler("track").params
    empty = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    prop = Climb().select(empty, Climb().estimator(10.0), *POS, -7.0, params, np.random.default_rng(0))
    assert prop is not None and 0 < math.hypot(prop.x - POS[0], prop.y - POS[1]) <= 15.0
    assert Climb(first_here=False).select(empty, Climb().estimator(10.0), *POS, -7.0, params,
                                          np.random.default_rng(0)) is None  # the search mode's step
    mate = ProbabilisticMap(GRID, 1, sigma2=1e-4)
    mate.record(0.0, 500.0, 500.0, -10.0)
    shared = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    shared.merge(mate)  # a teammate's sample is not this vehicle's own
    prop = Climb().select(shared, Climb().estimator(10.0), *POS, -7.0, params, np.random.default_rng(0))
    assert math.hypot(prop.x - POS[0], prop.y - POS[1]) <= 15.0


def test_a_start_one_decade_above_the_floor_finds_the_tail():
    """Tuning plume 24: the start (4 decades below 1e-7, 1 above the floor) on the tail's edge;
    the search mode's first step towards the area's centre lands on the floor and never came back."""
    from nbtrack.plume import family
    from nbtrack.sim.harness import HarnessConfig, fly

    m = family(24)
    config = HarnessConfig(hours=0.25, samplers=("track",), levels=(1e-7,))
    f = fly(m.field, make_sampler("track-climb", config.sampling), 1e-7, tuple(m.record["start"]), 24, config, "tail")
    assert f.on_level.any()


def test_on_a_line_of_samples_the_climb_steps_across_it():
    """Two own samples on a line along x: the wide fit knows the slope along it only; with
    across_share the step goes d_act across the line (along +-y), without it along the line."""
    m = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    for t, x in enumerate((825.0, 1005.0)):
        m.record(10.0 * t, x, 1005.0, -10.0 + 2e-4 * (x - 1005.0))  # the line's own slope, +x
    params = make_sampler("track").params
    on = Climb(zigzag_deg=0.0, momentum=0.0, across_share=0.0).select(m, Climb().estimator(10.0), *POS, -7.0, params,
                                                    np.random.default_rng(0))
    across = Climb(zigzag_deg=0.0, momentum=0.0, across_share=0.15).select(m, Climb().estimator(10.0), *POS, -7.0,
                                                                          params, np.random.default_rng(0))
    assert on is not None and abs(on.y - POS[1]) <= 15.0 and on.x - POS[0] >= 80.0  # along the line, +x
    assert across is not None and abs(across.x - POS[0]) <= 15.0 and 75.0 <= abs(across.y - POS[1]) <= 105.0


def test_where_the_climb_comes_back_to_its_own_ground_the_approach_mode_steps():
    """The wide fit near a small region can point back to where the vehicle came from (tuning plume
    24: a cycle between two cells for 700 s); a pick within revisit_m of an own sample is handed to
    the approach mode (None)."""
    params, rng = make_sampler("track").params, np.random.default_rng(0)
    first = Climb(revisit_m=0.0).select(tail_map(CLUSTER), Climb().estimator(10.0), *POS, -7.0, params, rng)
    m = tail_map([(first.x, first.y)] * 2 + CLUSTER)  # been there before (same exact plane: same fit; twice: same zigzag side)
    again = Climb(revisit_m=0.0).select(m, Climb().estimator(10.0), *POS, -7.0, params, np.random.default_rng(0))
    assert math.hypot(again.x - first.x, again.y - first.y) <= Climb().revisit_m  # without the rule: back there
    assert Climb().select(m, Climb().estimator(10.0), *POS, -7.0, params, np.random.default_rng(0)) is None
    assert Climb().select(tail_map(CLUSTER), Climb().estimator(10.0), *POS, -7.0, params,
                          np.random.default_rng(0)) is not None  # new ground: the climb steps


def test_on_a_plateau_short_of_the_level_track_climb_moves_on():
    """Within 0.5 decade of the level but every crossing estimated beyond d_act (a local maximum of
    the 35 m fits next to a cliff plume's source, tuning plume 34): ``track`` keeps sampling next to
    its own samples (the value gap dominates its score); ``track-climb`` takes the approach mode
    there (``approach_m``) and steps onto ground not sampled recently."""
    from nbtrack.sampling.track import make_track

    m = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    pts = [(POS[0] + dx, POS[1] + dy) for dx in (-20, -10, 0, 10, 20) for dy in (-20, 0, 20)] + [POS]
    for t, (x, y) in enumerate(pts):
        m.record(10.0 * t, x, y, -5.35 - 1e-5 * ((x - POS[0]) ** 2 + (y - POS[1]) ** 2))  # a dome at 0.35 decade
    sp = make_sampler("track").params
    near = make_track(sp, climb=Climb()).select(m, POS, 1e-5, np.random.default_rng(0))
    assert math.hypot(near.x - POS[0], near.y - POS[1]) <= 30.0
    away = make_sampler("track-climb").select(m, POS, 1e-5, np.random.default_rng(0))
    assert min(math.hypot(away.x - x, away.y - y) for x, y in pts) >= 30.0


def contour_map(slope: float, offset: float = 0.0):
    """A straight contour along x = 1005 m (log10 c = -7 + offset + slope (x - 1005), slope in
    decades per m), sampled on it from y = 805 m up to the vehicle at POS (coming from -y)."""
    m = ProbabilisticMap(GRID, 0, sigma2=1e-4)
    for t, y in enumerate(range(805, 1006, 20)):
        for dx in (-10.0, 10.0, 0.0):  # the newest sample at POS
            m.record(10.0 * t, 1005.0 + dx, float(y), -7.0 + offset + slope * dx)
    return m


@pytest.mark.parametrize("slope, offset, longest", [(0.03, 0.0, 20.0), (1e-3, 0.0, math.inf), (0.03, 0.4, math.inf),
                                                    (0.014, 0.0, math.inf)])
def test_on_a_steep_contour_track_climb_steps_short(slope, offset, longest):
    """Where the on-level band is narrow (+-0.25 decade at 0.03 decade/m: +-8 m) ``track`` takes its
    step ~d_act ahead along the contour (a plane's extrapolation); ``track-climb`` stays within
    max(20 m, 2 bands) of its own cell (``step_bands``). On a gentle slope (1e-3: bands of 250 m),
    where the own cell's estimate is off the level (0.4 decade), or on a moderate slope (0.014
    decade/m, fitted 0.0072 at the own cell from samples +-10 m across: below ``step_min_slope``,
    where the limit would be 69 m and the step 50 m), both step alike."""
    m = contour_map(slope, offset)
    far = make_sampler("track").select(m, POS, 1e-7, np.random.default_rng(0))
    near = make_sampler("track-climb").select(m, POS, 1e-7, np.random.default_rng(0))
    assert math.hypot(far.x - POS[0], far.y - POS[1]) >= 60.0 and far.y > POS[1]
    step = math.hypot(near.x - POS[0], near.y - POS[1])
    if math.isfinite(longest):
        assert 0.0 < step <= longest and near.y > POS[1]
    else:
        assert (near.x, near.y) == (far.x, far.y)
