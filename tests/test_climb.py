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


CLUSTER = [(1005.0 + dx, 1005.0 + dy) for dx in (-90, 0) for dy in (-90, 0, 90)] + [POS]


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
    a = make_sampler("track-climb").select(m, POS, 1e-7, np.random.default_rng(3))
    b = make_sampler("track").select(m, POS, 1e-7, np.random.default_rng(3))
    assert (a.x, a.y) == (b.x, b.y)


def test_momentum_keeps_the_direction_of_travel_uphill():
    """Flown north in a zigzag on a slope rising east: the step leans from east towards north."""
    m = tail_map([(1005.0 - (90 if k % 2 else 0), 1005.0 - 90 * k) for k in range(6, -1, -1)])
    params = make_sampler("track").params

    def angle(climb):
        return heading(climb.select(m, climb.estimator(10.0), *POS, -7.0, params, np.random.default_rng(0)))[0]

    assert abs(angle(Climb(momentum=0.0, zigzag_deg=0.0))) < 10.0  # the slope alone: east
    assert 30.0 <= angle(Climb(zigzag_deg=0.0)) <= 70.0  # with the travel north: in between


@pytest.mark.parametrize("kw", [{"step_m": 0.0}, {"zigzag_deg": 95.0}, {"momentum": -1.0}, {"memory": 0},
                                {"g_min": math.nan}])
def test_bad_climb_settings(kw):
    with pytest.raises(InputError, match="climb"):
        Climb(**kw)
