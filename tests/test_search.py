"""Issue 20: the area search (where a vehicle that has seen nothing of the plume heads)."""

import math

import numpy as np
import pytest

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import ProbabilisticMap
from nbtrack.plume.field import Field
from nbtrack.sampling import make_sampler
from nbtrack.sampling.search import AreaSearch
from nbtrack.sampling.track import make_track
from nbtrack.sim.harness import HarnessConfig, fly

GRID = Grid.from_extent(0.0, 4000.0, 0.0, 4000.0, 10.0)
CENTRE = (2000.0, 2000.0)
NONE = np.zeros((0, 2))
RNG = np.random.default_rng(0)


def floor_map(points, vehicle=0):
    """A map whose samples all read the floor (nothing seen), vehicle ``vehicle``'s."""
    m = ProbabilisticMap(GRID, vehicle, sigma2=1e-4)
    for t, (x, y) in enumerate(points):
        m.record(10.0 * t, x, y, -12.0)
    return m


def test_first_the_centre_then_the_nearest_unvisited_search_cell():
    s = AreaSearch()
    assert s.target(floor_map([(500.0, 500.0)]), 500.0, 500.0, NONE, math.inf, RNG) == CENTRE
    m = floor_map([(1500.0 + 100 * i, 1500.0 + 100 * i) for i in range(11)])  # the centre's diagonal
    x, y = s.target(m, 2505.0, 2505.0, NONE, math.inf, RNG)
    assert (x, y) in {(1500.0, 2500.0), (2500.0, 1500.0), (2500.0, 3500.0), (3500.0, 2500.0)}  # nearest, off the diagonal
    assert s.unvisited(m)[0].size == 16 - 2
    assert AreaSearch(cover=False).target(m, 2505.0, 2505.0, NONE, math.inf, RNG) == CENTRE


def test_the_team_shares_the_ground_and_keeps_together():
    m = floor_map([(1995.0, 1995.0), (2005.0, 2005.0)])  # centre reached; cells (1500, 1500), (2500, 2500) visited
    mate = np.array([[3000.0, 3200.0]])  # nearer than this vehicle to the cell (2500, 3500), its nearest
    assert AreaSearch().target(m, 2100.0, 3000.0, mate, 3000.0, RNG) in {(1500.0, 2500.0), (1500.0, 3500.0)}
    assert AreaSearch().target(m, 2100.0, 3000.0, NONE, math.inf, RNG) == (2500.0, 3500.0)  # alone: its nearest
    far = np.array([[3500.0, 3500.0]])  # every cell of this vehicle's side is more than 0.6 d_com from it
    x, y = AreaSearch().target(m, 500.0, 500.0, far, 1000.0, RNG)
    assert math.hypot(x - 3500.0, y - 3500.0) <= 600.0


def test_a_teammates_sighting_is_the_target():
    m = floor_map([(2000.0, 2000.0), (3805.0, 305.0)])
    m.record(30.0, 3705.0, 405.0, -11.0)  # a decade above the floor
    assert AreaSearch().target(m, 1000.0, 3000.0, NONE, math.inf, RNG) == (3705.0, 405.0)


@pytest.mark.parametrize("field", [{"cell_m": 0.0}, {"centre_m": -1.0}, {"team_share": 1.5}, {"cover": 1}])
def test_bad_settings_are_refused(field):
    with pytest.raises(InputError):
        AreaSearch(**field)


def corner_field():
    """A blob far from the centre and the start, exactly 0 elsewhere (as the family's plumes 1102, 1112, 1114)."""
    ys, xs = np.meshgrid(GRID.y, GRID.x, indexing="ij")
    r = np.hypot(xs - 3300.0, ys - 3300.0)
    return Field(GRID, np.where(r < 500.0, 1e-9 * np.exp(-r / 100.0), 0.0), "corner blob")


def test_a_plume_away_from_the_centre_is_found():
    cfg = HarnessConfig(hours=0.5, samplers=("track",))
    start = (705.0, 705.0)
    found = fly(corner_field(), make_sampler("track"), 1e-9, start, 0, cfg)
    assert np.any(found.sample_true_log10 > -11.5)
    # the search as it was (the centre only) circles the centre and never sees it
    old = make_track(cfg.sampling, area_search=AreaSearch(cover=False))
    circled = fly(corner_field(), old, 1e-9, start, 0, cfg)
    assert not np.any(circled.sample_true_log10 > -11.5)

