"""Baseline strategies: straddle, lawnmower (team sweep), boundary follower; team context binding."""

import math

import numpy as np
import pytest

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import CellStats, ImpactAreaEstimator, ProbabilisticMap, Window, literal_kernel
from nbtrack.config import Control, Sampling
from nbtrack.sampling import SAMPLERS, TeamContext, bind_team, make_sampler
from nbtrack.sampling.baselines import (
    BoundaryFollower,
    LawnmowerSampler,
    lane_spacing,
    ping_pong,
    straddle_score,
    sweep_path,
)

GRID = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
BIG = Grid.from_extent(0.0, 10000.0, 0.0, 10000.0, 10.0)
RNG = np.random.default_rng(0)


def cellwise_map(grid=GRID, vehicle=0):
    """A map whose samples inform only their own cell (d_imp = 0)."""
    return ProbabilisticMap(grid, vehicle, sigma2=1e-4, estimator=ImpactAreaEstimator(literal_kernel(0, 0.1)))


def test_every_baseline_is_registered_and_builds():
    for name in ("straddle", "lawnmower", "follower", "random", "paper"):
        assert name in SAMPLERS
        assert make_sampler(name, Sampling()).name == name


def test_straddle_score_is_bryan_et_al():
    w = Window(0, 1, 0, 3)
    stats = CellStats(w, np.array([[-6.0, -7.0, -9.0]]), np.array([[0.04, 0.01, np.inf]]), np.array([[25, 100, 0]]))
    s = straddle_score(stats, -7.0, (0, 0))
    assert s[0, 0] == pytest.approx(1.96 * 0.2 - 1.0)
    assert s[0, 1] == pytest.approx(1.96 * 0.1)
    assert s[0, 2] == math.inf  # nothing known: the widest interval


def test_straddle_picks_the_best_score_of_the_action_area():
    m = cellwise_map()
    params = Sampling(action_range=20.0, impact_range=0.0)
    w = Window.around(GRID, 505.0, 505.0, 20.0)
    for iy in range(w.iy0, w.iy1):  # every cell of the 5 x 5 action area known, far from the level
        for ix in range(w.ix0, w.ix1):
            m.record(0.0, *GRID.centre_of(iy, ix), -9.0)
    target = GRID.centre_of(w.iy0 + 1, w.ix0 + 3)
    m.record(0.0, *target, -7.1)  # closest to the level 1e-7
    s = make_sampler("straddle", params)
    assert s.propose(m, (505.0, 505.0), 1e-7, np.random.default_rng(1)) == pytest.approx(target)


def test_team_context_is_checked():
    for bad in (dict(vehicle=3, n_vehicles=3), dict(vehicle=0, n_vehicles=0), dict(vehicle=0, n_vehicles=2, duration=0)):
        with pytest.raises(InputError):
            TeamContext(grid=GRID, **bad)


def test_bind_team_is_a_no_op_for_samplers_without_bind():
    s = make_sampler("random", Sampling())
    assert bind_team(s, TeamContext(0, 1, GRID)) is s


@pytest.mark.parametrize("duration", [600.0, 7200.0, 6.5 * 3600])
def test_sweep_keeps_the_team_within_d_com_and_covers_the_area(duration):
    n, along = 3, 90.0
    teams = [TeamContext(i, n, BIG, duration) for i in range(n)]
    s = lane_spacing(teams[0], along, 1.0, 180.0)
    assert along <= s <= 0.9 * 3000.0 / (n - 1) + 1e-9
    paths = [sweep_path(t, s, along) for t in teams]
    assert len({len(p) for p in paths}) == 1  # in step: same number of waypoints
    stacked = np.stack(paths)  # (vehicle, k, 2)
    for i in range(n):
        for j in range(i + 1, n):
            assert np.linalg.norm(stacked[i] - stacked[j], axis=1).max() <= 0.9 * 3000.0 + 1e-6
    for p in paths:
        assert np.all(BIG.contains(p[:, 0], p[:, 1]))
        assert np.linalg.norm(np.diff(p, axis=0), axis=1).max() <= along + 1e-6
    lanes = np.unique(np.round(np.concatenate([p[:, 1] for p in paths]), 6))
    lanes = np.array([y for y in lanes if np.sum(np.isclose(stacked[..., 1], y)) > 10])  # lanes, not joins
    gaps = np.diff(np.concatenate([[BIG.ymin], lanes, [BIG.ymax]]))
    assert gaps.max() <= s + 1e-6  # the lanes tile the height


def test_longer_missions_get_denser_lanes():
    short, long = (lane_spacing(TeamContext(0, 3, BIG, d), 90.0, 1.0, 180.0) for d in (1800.0, 6.5 * 3600))
    assert long < short


def test_lawnmower_proposes_the_waypoint_after_its_own_samples():
    team = TeamContext(1, 3, BIG, 7200.0)
    lm = LawnmowerSampler(Sampling(), team)
    m = cellwise_map(BIG, vehicle=1)
    path = lm.path(m)
    first = lm.propose(m, (500.0, 500.0), 1e-7, RNG)
    assert first == pytest.approx(BIG.centre_of(*BIG.cell_of(*path[0])))
    assert lm.propose(m, (500.0, 500.0), 1e-7, RNG) == first  # expired: the same waypoint again
    m.record(0.0, *first, -9.0)
    other = cellwise_map(BIG, vehicle=0)
    other.record(0.0, 5.0, 5.0, -9.0)
    m.merge(other)  # a teammate's sample does not advance this vehicle
    assert lm.propose(m, first, 1e-7, RNG) == pytest.approx(BIG.centre_of(*BIG.cell_of(*path[1])))


def test_ping_pong_flies_the_path_back_and_forth():
    assert [ping_pong(k, 3) for k in range(7)] == [0, 1, 2, 1, 0, 1, 2]
    assert ping_pong(5, 1) == 0


def test_simulation_binds_each_vehicle_to_its_team_context():
    from nbtrack.scenario import paper_scenario
    from nbtrack.sim.loop import Mission
    from nbtrack.plume import default_plume

    scn = paper_scenario()
    scn = scn.replace(sampling={**scn.sampling.model_dump(), "strategy": "lawnmower"})
    mission = Mission(scn, default_plume())
    samplers = [v.sampler for v in mission.vehicles]
    assert [s.team.vehicle for s in samplers] == [0, 1, 2]
    assert {s.team.n_vehicles for s in samplers} == {3}
    assert samplers[0].team.duration == scn.duration and samplers[0].team.control == scn.control


def test_follower_searches_straight_then_turns_toward_the_level():
    f = BoundaryFollower(Sampling(), step=100.0, turn=30.0)
    m = cellwise_map()
    first = f.propose(m, (105.0, 105.0), 1e-7, RNG)  # no samples: toward the centre (500, 500)
    assert first[0] > 105 and first[1] > 105 and abs(first[0] - first[1]) < 11
    m.record(0.0, 105.0, 505.0, -9.0)
    m.record(1.0, 205.0, 505.0, -9.0)  # heading +x, never reached the level: straight on
    assert f.propose(m, (205.0, 505.0), 1e-7, RNG) == pytest.approx((305.0, 505.0))
    m.record(2.0, 305.0, 505.0, -6.0)  # above the level: turn right (clockwise)
    x, y = f.propose(m, (305.0, 505.0), 1e-7, RNG)
    assert y < 505.0 and x > 305.0
    m.record(3.0, 405.0, 505.0, -8.0)  # below after a crossing: turn left
    x, y = f.propose(m, (405.0, 505.0), 1e-7, RNG)
    assert y > 505.0 and x > 405.0


def test_follower_turns_away_from_the_border():
    f = BoundaryFollower(Sampling(), step=100.0)
    m = cellwise_map()
    m.record(0.0, 805.0, 505.0, -9.0)
    m.record(1.0, 955.0, 505.0, -9.0)  # heading +x into the border
    x, y = f.propose(m, (955.0, 505.0), 1e-7, RNG)
    assert GRID.contains(x, y)
