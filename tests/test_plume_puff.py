"""The embedded dynamic plume (issue 16): the Gaussian puff model against the steady plume, its mass
balance, a release that stops, and its validated schedules."""

import numpy as np
import pytest

from nbtrack import scenario
from nbtrack.config import Puff, SourcePoint, WindPoint
from nbtrack.errors import InputError
from nbtrack.plume import PlumeField, PuffField
from nbtrack.plume.gaussian import gaussian_plume

SOURCE = (1000.0, 5000.0)
STEADY = dict(strength=1.5, wind_speed=3.0, source_height=10.0, stability="B")


def _puff(**kw) -> PuffField:
    kw.setdefault("wind", (WindPoint(t=0.0, direction=270.0, speed=3.0, stability="B"),))  # towards +x
    return PuffField(Puff(source_x=SOURCE[0], source_y=SOURCE[1], **kw))


def test_constant_wind_reproduces_the_steady_gaussian_plume():
    """Once the puffs overlap (s >= 200 m: sigma_y >= 31 m against 15 m between puffs) the puff sum is
    the steady plume of the same Q, u, H and class, to 1 % along the centreline (s = 200 m .. 8 km,
    any time: the source has been on forever) and to 1.5 % out to 200 m (1.4 sigma_y) crosswind at 2 km."""
    f = _puff()
    assert isinstance(f, PlumeField) and f.is_dynamic and f.span is None
    s = np.array([200.0, 500.0, 1000.0, 2000.0, 4000.0, 8000.0])
    for t in (0.0, 4321.5):
        ratio = f.at(SOURCE[0] + s, SOURCE[1], t) / gaussian_plume(s, 0.0, 0.0, **STEADY)
        np.testing.assert_allclose(ratio, 1.0, atol=0.01)
    n = np.array([-200.0, -50.0, 50.0, 100.0, 200.0])
    ratio = f.at(SOURCE[0] + 2000.0, SOURCE[1] + n, 100.0) / gaussian_plume(2000.0, n, 0.0, **STEADY)
    np.testing.assert_allclose(ratio, 1.0, atol=0.015)
    # the whole frame is the same sum, at the cell centres
    fr = f.frame(100.0)
    xs, ys = fr.grid.x[[150, 300, 600]], fr.grid.y[[500, 510, 480]]
    np.testing.assert_allclose(fr.at(xs, ys), f.at(xs, ys, 100.0), rtol=1e-9)


def test_mass_is_conserved_while_the_puffs_are_inside_the_area():
    """Source on over [0, 300) s: at 600 s every puff is between 900 and 1800 m downwind, inside the area,
    with sigma_y >= 140 m >> the 10 m cells; the puffs carry exactly the 450 kg released and the grid
    integral of the vertical column holds it to 0.1 %."""
    src = (SourcePoint(t=-10.0, strength=0.0), SourcePoint(t=0.0, strength=1.5), SourcePoint(t=300.0, strength=0.0))
    f = _puff(source=src)
    p = f.puffs(600.0)
    assert p.mass.sum() == pytest.approx(450.0, rel=1e-12)
    assert p.travel.min() >= 900.0 - 1e-9 and p.travel.max() <= 1800.0 + 1e-9
    column = f.grid_values(600.0, column=True)
    assert column.sum() * f.grid.dx**2 == pytest.approx(450.0, rel=1e-3)
    # the tail (900 m downwind) has passed: 700 m = 5 sigma_y from it, 1e-4 of the cloud's middle
    assert f.at(SOURCE[0] + 200.0, SOURCE[1], 600.0) < 1e-4 * f.at(SOURCE[0] + 1350.0, SOURCE[1], 600.0)


def test_release_stop_decays_the_concentration():
    """The source stops at 3600 s: at 2 km downwind (660 s of travel at 3 m/s) the concentration holds
    until the last puffs pass and then falls, and near the source it is gone."""
    f = _puff(source=(SourcePoint(t=0.0, strength=1.5), SourcePoint(t=3600.0, strength=0.0)))
    x, y = SOURCE[0] + 2000.0, SOURCE[1]
    c = f.at(x, y, np.array([3000.0, 3600.0, 4000.0, 4400.0, 4800.0, 6000.0]))
    steady = gaussian_plume(2000.0, 0.0, 0.0, **STEADY)
    assert c[0] == pytest.approx(steady, rel=0.01) and c[1] == pytest.approx(steady, rel=0.01)
    assert np.all(np.diff(c[2:]) < 0) and c[3] < 0.5 * steady and c[-1] < 1e-6 * steady
    assert f.frame(8000.0).values[:, :300].max() < 1e-12  # the first 3 km are clear


def test_a_veering_wind_turns_the_plume():
    """Wind from the west, then from the south-west an hour later: the centreline at 2 km turns."""
    wind = (WindPoint(t=0.0, direction=270.0, speed=3.0), WindPoint(t=3600.0, direction=225.0, speed=3.0))
    f = _puff(wind=wind)
    east = (SOURCE[0] + 2000.0, SOURCE[1])
    north_east = (SOURCE[0] + 2000.0 / np.sqrt(2), SOURCE[1] + 2000.0 / np.sqrt(2))
    assert f.at(*east, 0.0) > 100 * f.at(*north_east, 0.0)
    assert f.at(*north_east, 7200.0) > 100 * f.at(*east, 7200.0)


def test_schedules_are_validated_naming_the_field():
    base = scenario.paper_scenario().model_dump()
    for change, field in (({"wind": [{"t": 0.0}, {"t": 0.0}]}, "puff.wind[1].t"),
                          ({"source": [{"t": 5.0, "strength": 1.0}, {"t": 1.0, "strength": 0.0}]}, "puff.source[1].t"),
                          ({"extent": [0.0, 10.0, 0.0, 1000.0]}, "puff.extent"),({"wind": [{"t": 0.0, "speed": 0.1}]}, "puff.wind[0].speed"),
                          ({"wind": [{"t": 0.0, "stability": "G"}]}, "puff.wind[0].stability"),
                          ({"source": [{"t": 0.0, "strength": -1.0}]}, "puff.source[0].strength")):
        with pytest.raises(InputError) as err:
            scenario.from_dict({**base, "plume": "puff", "puff": change})
        assert err.value.field == field
    with pytest.raises(InputError, match="puff"):
        scenario.from_dict({**base, "puff": {}})  # a [puff] section the default plume would ignore
