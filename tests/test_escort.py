"""The escort rule: inner-level vehicles step towards a far outer-level teammate once their own
level is well sampled; otherwise they are the wrapped sampler."""

import numpy as np

from nbtrack.grid import Grid
from nbtrack.mapping import Sample
from nbtrack.config import Control, Sampling
from nbtrack.sampling import TeamContext, make_sampler, new_map
from nbtrack.mapping.frame import PlumeFrame
from nbtrack.sampling.escort import Escort

GRID = Grid.from_extent(0, 10000, 0, 10000, 10.0)
PARAMS = Sampling()


class Fixed:
    """A stand-in inner sampler that always proposes the same point."""

    def propose(self, map, position, level, rng):
        return (1005.0, 1005.0)


def team_map(on_level: int, mate_at: tuple[float, float]):
    """A map of vehicle 1 (level 1e-5) with ``on_level`` of its own samples at 1e-5 near (1000, 1000)
    and one sample of vehicle 0 (level 1e-7) at ``mate_at``."""
    m = new_map(PARAMS, GRID, 1)
    for k in range(on_level):
        m.record(float(k), 1000.0 + 10 * (k % 30), 1000.0 + 10 * (k // 30), -5.0)
    m.add(Sample(id=(0 << 40) | 0, vehicle=0, t=float(on_level), x=mate_at[0], y=mate_at[1], z=-7.0))
    return m


def escort():
    e = Escort(Fixed(), PARAMS, stretch=0.85, min_on_level=50)
    e.bind(TeamContext(1, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-5)))
    return e


def test_steps_towards_a_far_outer_teammate_once_its_level_is_sampled():
    e = escort()
    here = np.array([1100.0, 1100.0])
    x, y = e.propose(team_map(60, (4000.0, 1100.0)), here, 1e-5, np.random.default_rng(0))
    assert np.hypot(x - here[0], y - here[1]) <= PARAMS.action_range + 10
    assert x > here[0] + 70 and abs(y - here[1]) <= 10  # towards the teammate, one action range
    assert e.escorting == 1


def test_tracks_its_own_level_when_not_stretched_or_not_yet_sampled():
    e = escort()
    rng = np.random.default_rng(0)
    here = np.array([1100.0, 1100.0])
    assert e.propose(team_map(60, (2000.0, 1100.0)), here, 1e-5, rng) == (1005.0, 1005.0)  # 900 m < 0.85 d_com
    assert e.propose(team_map(10, (4000.0, 1100.0)), here, 1e-5, rng) == (1005.0, 1005.0)  # own level unfinished
    assert e.escorting == 0


def test_the_outermost_vehicle_never_escorts():
    e = Escort(Fixed(), PARAMS, min_on_level=1)
    e.bind(TeamContext(0, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-5)))
    m = new_map(PARAMS, GRID, 0)
    for k in range(5):
        m.record(float(k), 1000.0 + 10 * k, 1000.0, -7.0)
    m.add(Sample(id=(1 << 40) | 0, vehicle=1, t=9.0, x=9000.0, y=9000.0, z=-5.0))
    assert e.propose(m, np.array([1000.0, 1000.0]), 1e-7, np.random.default_rng(0)) == (1005.0, 1005.0)


def test_registered_and_bound_through_the_registry():
    s = make_sampler("track-escort", PARAMS)
    s.bind(TeamContext(0, 3, GRID, levels=(1e-7, 1e-6, 1e-5)))
    assert s.team.levels == (1e-7, 1e-6, 1e-5)


def test_escorts_fan_out_instead_of_converging_on_one_line():
    """Vehicle 2 (1e-5) escorts vehicle 0 (1e-7, far east); vehicle 1 (1e-6) is 30 m north of it.
    With the spread rule the step still heads east but away from vehicle 1 (vehicles yield to
    lower indices); without, it is the straight step, whoever is near."""
    from nbtrack.sampling.track import Spread

    m = new_map(PARAMS, GRID, 2)
    for k in range(60):
        m.record(float(k), 1000.0 + 10 * (k % 30), 1000.0 + 10 * (k // 30), -5.0)
    m.add(Sample(id=(0 << 40) | 0, vehicle=0, t=60.0, x=4000.0, y=1100.0, z=-7.0))
    m.add(Sample(id=(1 << 40) | 0, vehicle=1, t=60.0, x=1100.0, y=1130.0, z=-6.0))
    team = TeamContext(2, 3, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-6, 1e-5))
    here = np.array([1100.0, 1100.0])
    fan = Escort(Fixed(), PARAMS, min_on_level=50, spread=Spread())
    fan.bind(team)
    x, y = fan.propose(m, here, 1e-5, np.random.default_rng(0))
    assert x > here[0] + 30 and y < here[1] - 30  # east, and south: away from vehicle 1
    assert np.hypot(x - here[0], y - here[1]) <= PARAMS.action_range * np.sqrt(2) + 10
    straight = Escort(Fixed(), PARAMS, min_on_level=50)
    straight.bind(team)
    x, y = straight.propose(m, here, 1e-5, np.random.default_rng(0))
    assert x > here[0] + 70 and abs(y - here[1]) <= 10


def test_a_forgotten_level_is_not_well_sampled_and_is_tracked_again():
    """With process noise the own level counts only the samples the map still counts (docs/dynamic.md)."""
    q = 1e-5
    forgetting = Sampling(process_noise=q)
    e = Escort(Fixed(), forgetting, stretch=0.85, min_on_level=50)
    e.bind(TeamContext(1, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-5)))
    here, rng = np.array([1100.0, 1100.0]), np.random.default_rng(0)
    fresh = new_map(forgetting, GRID, 1)
    stale = new_map(forgetting, GRID, 1)
    for m, t0 in ((fresh, 0.0), (stale, -7000.0)):  # the memory at q = 1e-5 is 6240 s
        for k in range(60):
            m.record(t0 + k, 1000.0 + 10 * (k % 30), 1000.0 + 10 * (k // 30), -5.0)
        m.add(Sample(id=0, vehicle=0, t=60.0, x=4000.0, y=1100.0, z=-7.0))
    assert e.propose(fresh, here, 1e-5, rng) != (1005.0, 1005.0)  # escorts
    assert e.propose(stale, here, 1e-5, rng) == (1005.0, 1005.0)  # its level forgotten: back to it


def reach_map(far_z: float, far_x: float = 5000.0):
    """A map in the plume frame (source (1000, 5000), wind from 270 deg: the axis is +x) of vehicle 0
    (level 1e-7) with 60 on-level samples on its contour 1 km off the axis and one sample on the axis
    at ``far_x`` with log10 value ``far_z``."""
    frame = PlumeFrame((1000.0, 5000.0))
    m = new_map(PARAMS, GRID, 0, frame)
    for k in range(60):
        m.record(float(k), 1500.0 + 50.0 * k, 6000.0, -7.0, (270.0, 4.0))
    m.record(60.0, far_x, 5000.0, far_z, (270.0, 4.0))
    return m


def test_the_outer_vehicle_reaches_down_the_axis_while_the_region_is_open():
    e = Escort(Fixed(), PARAMS.model_copy(update={"outer_reach": True}), min_on_level=50)
    e.bind(TeamContext(0, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-5)))
    here, rng = np.array([4000.0, 6000.0]), np.random.default_rng(0)
    x, y = e.propose(reach_map(-6.5), here, 1e-7, rng)  # the farthest axis sample is above 1e-7: open
    aim = np.array([5000.0 + 2 * PARAMS.action_range, 5000.0])
    assert np.hypot(x - here[0], y - here[1]) <= PARAMS.action_range + 10
    assert np.dot([x - here[0], y - here[1]], aim - here) > 0.9 * PARAMS.action_range * np.hypot(*(aim - here))
    assert e.reaching == 1
    assert e.propose(reach_map(-8.0), here, 1e-7, rng) == (1005.0, 1005.0)  # below the level: closed there
    assert e.propose(reach_map(-6.5, 9700.0), here, 1e-7, rng) == (1005.0, 1005.0)  # at the border
    off = Escort(Fixed(), PARAMS, min_on_level=50)  # sampling.outer_reach off (the default)
    off.bind(TeamContext(0, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-5)))
    assert off.propose(reach_map(-6.5), here, 1e-7, rng) == (1005.0, 1005.0)
    inner = Escort(Fixed(), PARAMS.model_copy(update={"outer_reach": True}), min_on_level=50)
    inner.bind(TeamContext(0, 2, GRID, control=Control(d_com=3000.0), levels=(1e-7, 1e-8)))  # not the outermost
    assert inner.propose(reach_map(-6.5), here, 1e-7, rng) == (1005.0, 1005.0)
