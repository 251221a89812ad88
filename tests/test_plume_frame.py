"""A map in the plume's frame (issue 16): samples re-projected about the source by the change of the
measured wind since they were taken; a steady wind is the ground frame; merging stays a union."""

import dataclasses
import math

import numpy as np
import pytest

from nbtrack import scenario, sim
from nbtrack.config import Puff, Sampling, WindPoint
from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import Window
from nbtrack.mapping.frame import DIRECTION_STEP_DEG, PlumeFrame, StabilityHistory
from nbtrack.mapping.gradient import LocalLinearEstimator
from nbtrack.plume import FramedField, ListFrames, PuffField
from nbtrack.sampling import new_map
from nbtrack.sim.frame import briggs_spread, plume_frame, samples_in_frame
from nbtrack.sim.timeline import Timeline

GRID = Grid(0.0, 0.0, 10.0, 100, 100)
SOURCE = (200.0, 300.0)
FRAME = PlumeFrame(SOURCE)


def test_a_sample_taken_at_phi_is_rotated_about_the_source_by_the_wind_change():
    # 500 m downwind of the source in a wind from 270 deg (axis +x); the wind veers 30 deg to 300:
    # the axis turns clockwise by 30 deg, to -30 deg from +x
    x, y, z = FRAME.project([SOURCE[0] + 500.0], [SOURCE[1]], [-6.0], [270.0], [3.0], FRAME.reference(300.0, 3.0))
    assert x[0] == pytest.approx(SOURCE[0] + 500.0 * math.cos(math.radians(-30.0)))
    assert y[0] == pytest.approx(SOURCE[1] + 500.0 * math.sin(math.radians(-30.0)))
    assert z[0] == -6.0  # same speed: no dilution
    # distances to the source are kept, for any change; backing the wind by dphi undoes veering by it
    rng = np.random.default_rng(3)
    px, py = rng.uniform(0, 1000, 20), rng.uniform(0, 1000, 20)
    dphi = rng.uniform(-40, 40, 20)
    dphi[0] = 17.5  # on the lattice: the rotation is exact
    qx, qy, _ = FRAME.project(px, py, np.full(20, -7.0), 250.0, 3.0, FRAME.reference(250.0 + dphi[0], 3.0))
    rx, ry, _ = FRAME.project(qx, qy, np.full(20, -7.0), 250.0 + dphi[0], 3.0, FRAME.reference(250.0, 3.0))
    np.testing.assert_allclose(np.hypot(qx - SOURCE[0], qy - SOURCE[1]), np.hypot(px - SOURCE[0], py - SOURCE[1]))
    np.testing.assert_allclose(rx, px)
    np.testing.assert_allclose(ry, py)


def test_dilution_shifts_the_log_value_by_the_speed_ratio_and_keeps_the_floor():
    _, _, z = FRAME.project([300.0, 300.0], [300.0, 300.0], [-6.0, -12.0], [270.0, 270.0], [3.0, 3.0],
                           FRAME.reference(270.0, 5.0), floor_log10=-12.0)
    assert z[0] == pytest.approx(-6.0 + math.log10(3.0 / 5.0), abs=1e-3)  # within the speed lattice
    assert z[1] == -12.0
    _, _, z = PlumeFrame(SOURCE, dilution=False).project([300.0], [300.0], [-6.0], [270.0], [3.0], FRAME.reference(270.0, 5.0))
    assert z[0] == -6.0


def test_winds_are_compared_on_a_lattice():
    assert FRAME.reference(245.0, 3.0) == FRAME.reference(245.0 + 0.4 * DIRECTION_STEP_DEG, 3.0 * 1.0002)
    assert FRAME.reference(245.0 + DIRECTION_STEP_DEG, 3.0)[0] == FRAME.reference(245.0, 3.0)[0] + 1
    # a wind off the lattice seen in itself does not move (the steady wind is the ground frame)
    x, y, z = FRAME.project([700.0], [800.0], [-6.0], [245.013], [3.1234], FRAME.reference(245.013, 3.1234))
    assert (x[0], y[0], z[0]) == (700.0, 800.0, -6.0)


def _samples(rng, n, winds):
    """``n`` samples (t, x, y, z) with winds drawn from ``winds`` (direction, speed)."""
    out = []
    for k in range(n):
        d, s = winds[k % len(winds)]
        out.append((float(k), float(rng.uniform(100, 900)), float(rng.uniform(100, 900)), float(rng.uniform(-9, -5)),
                    (d, s)))
    return out


def _assert_same_stats(a, b, win, estimators=(None, LocalLinearEstimator(10.0))):
    """Maps ``a`` and ``b`` give bit-identical cell means and variances in ``win`` with each estimator."""
    for est in estimators:
        sa, sb = a.stats(win, est), b.stats(win, est)
        np.testing.assert_array_equal(sa.mean, sb.mean)
        np.testing.assert_array_equal(sa.var, sb.var)


def test_a_steady_wind_gives_the_ground_frame_exactly():
    rng = np.random.default_rng(0)
    ground = new_map(Sampling(process_noise=1e-5), GRID, 0)
    plume = new_map(Sampling(process_noise=1e-5), GRID, 0, FRAME)
    for t, x, y, z, wind in _samples(rng, 60, [(245.0, 3.0)]):
        ground.record(t, x, y, z)
        plume.record(t, x, y, z, wind)
    _assert_same_stats(ground, plume, Window(10, 60, 10, 60))


def test_a_plume_frame_map_sees_old_samples_turned_with_the_wind():
    m = new_map(Sampling(), GRID, 0, FRAME)
    m.record(0.0, SOURCE[0] + 400.0, SOURCE[1], -6.0, (270.0, 3.0))  # on the old axis (+x)
    m.record(10.0, 900.0, 900.0, -9.0, (180.0, 3.0))  # now the wind is from the south: axis +y
    turned = m.samples_in(Window.around(GRID, SOURCE[0], SOURCE[1] + 400.0, 20.0))
    assert len(turned) == 1 and turned.z[0] == -6.0
    assert turned.x[0] == pytest.approx(SOURCE[0], abs=1e-9) and turned.y[0] == pytest.approx(SOURCE[1] + 400.0)
    assert len(m.samples_in(Window.around(GRID, SOURCE[0] + 400.0, SOURCE[1], 20.0))) == 0
    assert m.column("x")[0] == SOURCE[0] + 400.0  # the record itself is where it was taken


def test_merging_maps_in_the_plume_frame_is_commutative_and_idempotent():
    rng = np.random.default_rng(1)
    winds = [(215.0 + 3.0 * k, 3.0 + 0.1 * k) for k in range(10)]
    a, b = new_map(Sampling(process_noise=1e-5), GRID, 0, FRAME), new_map(Sampling(process_noise=1e-5), GRID, 1, FRAME)
    for k, (t, x, y, z, wind) in enumerate(_samples(rng, 80, winds)):
        (a if k % 3 else b).record(t, x, y, z, wind)
    ab, ba = a.copy(), b.copy()
    win = Window(0, 100, 0, 100)
    ab.stats(win)  # a projection made before the merge must not change what the merged map says
    ab.merge(b)
    ba.merge(a)
    ba.merge(a)  # idempotent
    assert ab.ids == ba.ids
    _assert_same_stats(ab, ba, win)


def test_a_plume_frame_map_refuses_samples_without_a_wind():
    m = new_map(Sampling(), GRID, 0, FRAME)
    with pytest.raises(InputError, match="sample.wind"):
        m.record(0.0, 100.0, 100.0, -7.0)


SMALL = """
name = "frame"
duration = 60.0
seed = 2
plume = "puff"
vehicles = [{start = [1300.0, 1200.0], level = 1e-6}]
[sampling]
map_frame = "plume"
process_noise = 1e-5
[control]
time_limit = 30.0
[output]
progress = false
[puff]
source_x = 500.0
source_y = 500.0
extent = [0.0, 3000.0, 0.0, 3000.0]
wind = [{t = 0.0, direction = 225.0, speed = 3.0}, {t = 600.0, direction = 250.0, speed = 4.0}]
"""


def test_bad_plume_frame_configurations_name_the_field():
    scn = scenario.from_toml(SMALL)
    with pytest.raises(InputError, match="sampling.map_frame"):  # the steady default plume: no wind schedule
        sim.run(scn.replace(plume="default", puff=None), steps=1)
    series = FramedField(GRID, [0.0, 600.0], ListFrames([np.zeros(GRID.shape)] * 2))  # frames, as a NetCDF file
    with pytest.raises(InputError, match="sampling.map_frame"):
        plume_frame(scn, series)
    frame = plume_frame(scn, PuffField(scn.puff))
    assert frame.source == (500.0, 500.0)  # the field's source unless stated
    assert plume_frame(scn.replace(sampling={**scn.sampling.model_dump(), "frame_source": [10.0, 20.0]}),
                       PuffField(scn.puff)).source == (10.0, 20.0)

    class Windy:  # a field with a wind but no source
        is_dynamic = True

        def wind(self, t):
            return np.full(np.shape(t), 245.0), np.full(np.shape(t), 3.0), np.zeros(np.shape(t), int)
    with pytest.raises(InputError, match="sampling.frame_source"):
        plume_frame(scn, Windy())
    with pytest.raises(Exception, match="map_frame"):
        scenario.from_toml(SMALL.replace('map_frame = "plume"', 'map_frame = "air"'))


def test_the_mission_maps_and_the_map_at_t_use_the_same_projection():
    scn = scenario.from_toml(SMALL)
    fld = PuffField(scn.puff)
    mission = sim.loop.Mission(scn, fld)
    for _ in range(40):
        mission.step()
    m = mission.vehicles[0].map
    p = m.projected()
    tl = mission.timeline
    s = tl.samples(mission.record)
    seen = tl.in_frame(s, m.now)  # the map at t of the metrics and figures, at the map's "now"
    order = np.argsort(m.column("t"), kind="stable")  # one vehicle: insertion order is time order
    np.testing.assert_allclose(seen["x"], p.x[order], rtol=0, atol=1e-9)
    np.testing.assert_allclose(seen["y"], p.y[order], rtol=0, atol=1e-9)
    np.testing.assert_allclose(seen["z"], p.z[order], rtol=0, atol=1e-12)
    assert not np.allclose(seen["x"], s["x"])  # the wind turned over the 40 s: the samples moved


def test_a_plume_frame_mission_resumes_byte_identically(tmp_path):
    scn = scenario.from_toml(SMALL).replace(duration=50.0, output={"progress": False, "checkpoint_minutes": 0.5})
    sim.run(scn, out=tmp_path / "straight")
    sim.run(scn, out=tmp_path / "split", steps=40)
    sim.resume(tmp_path / "split")
    for name in ("samples.csv", "trajectories.csv", "metrics_over_time.csv"):
        assert (tmp_path / "straight" / name).read_bytes() == (tmp_path / "split" / name).read_bytes(), name


# --- the stability class in the frame (sampling.frame_stability) ---------------------------------

SOURCE_B = (1000.0, 5000.0)
B, C = 1.0, 2.0  # class indices


def _b_to_c_field(change: float = 4000.0) -> PuffField:
    """A steady wind from 270 deg (axis +x) at 4 m/s whose class steps from B to C at ``change`` s."""
    return PuffField(Puff(source_x=SOURCE_B[0], source_y=SOURCE_B[1], wind_interpolation="step",
                          wind=(WindPoint(t=0.0, direction=270.0, speed=4.0, stability="B"),
                                WindPoint(t=change, direction=270.0, speed=4.0, stability="C"))))


def _stable_frame(spread=briggs_spread) -> PlumeFrame:
    return PlumeFrame(SOURCE_B, True, spread, 10.0, 0.0, 12_000.0)


def _b_transects(fld, t: float):
    """Samples of ``fld`` at ``t`` s across the plume at 2, 3, 4 and 6 km downwind (above 1e-9 kg/m^3)."""
    x = np.repeat(SOURCE_B[0] + np.array([2000.0, 3000.0, 4000.0, 6000.0]), 41)
    y = SOURCE_B[1] + np.tile(np.linspace(-800.0, 800.0, 41), 4)
    c = fld.at(x, y, t)
    ok = c > 1e-9
    return x[ok], y[ok], np.log10(c[ok])


def test_samples_taken_under_class_b_mapped_to_class_c_match_the_c_truth():
    fld = _b_to_c_field()
    x, y, z = _b_transects(fld, 3600.0)  # the steady class-B plume
    t_now = 4000.0 + 9000.0 / 4.0 + 600.0  # the class-C front has passed 9 km
    n = z.size
    history = StabilityHistory.of(np.append(np.full(n, 3600.0), [4000.0, t_now]), np.append(np.full(n, B), [C, C]))
    args = (x, y, z, np.full(n, 270.0), np.full(n, 4.0))
    for frame, worse in ((_stable_frame(), False), (_stable_frame(None), True)):
        px, py, pz = frame.project(*args, frame.reference(270.0, 4.0, t_now, history), -12.0, np.full(n, 3600.0),
                                   np.full(n, B))
        err = np.sqrt(np.mean((pz - np.log10(np.maximum(fld.at(px, py, t_now), 1e-30))) ** 2))
        assert (err > 0.3) if worse else (err < 0.05), err  # 0.41 decades as taken, 0.01 mapped
    # the mapped samples keep their downwind distance and are drawn towards the (narrower) axis
    assert np.allclose(px, x) and (np.abs(py - SOURCE_B[1]) <= np.abs(y - SOURCE_B[1]) + 1e-9).all()


def test_the_class_change_travels_down_the_plume_as_a_front():
    frame = _stable_frame()
    x = SOURCE_B[0] + np.array([1000.0, 5000.0])  # 1 km and 5 km downwind, 200 m off the axis
    y = np.full(2, SOURCE_B[1] + 200.0)
    history = StabilityHistory.of([0.0, 4000.0], [B, C])
    t_now = 4000.0 + 2000.0 / 4.0  # the front is 2 km down: 1 km is under C now, 5 km still under B
    px, py, pz = frame.project(x, y, np.full(2, -7.0), np.full(2, 270.0), np.full(2, 4.0),
                               frame.reference(270.0, 4.0, t_now, history), -12.0, np.zeros(2), np.full(2, B))
    sy_b, _ = briggs_spread(np.array([1000.0]), 1)
    sy_c, _ = briggs_spread(np.array([1000.0]), 2)
    assert py[0] - SOURCE_B[1] == pytest.approx(200.0 * sy_c[0] / sy_b[0]) and pz[0] > -7.0  # narrower, higher
    assert (px[1], py[1], pz[1]) == (x[1], y[1], -7.0)  # beyond the front: as taken
    # samples taken under C at 4400 s: at 1 km released under C (4150 s), at 5 km under B (3150 s)
    _, py, _ = frame.project(x, y, np.full(2, -7.0), np.full(2, 270.0), np.full(2, 4.0),
                             frame.reference(270.0, 4.0, 4000.0 + 9000.0 / 4.0, history), -12.0, np.full(2, 4400.0),
                             np.full(2, C))
    assert py[0] == y[0] and py[1] < y[1]  # 1 km: C then and now; 5 km: B then, C now


def test_the_class_history_is_a_function_of_the_sample_set():
    rng = np.random.default_rng(4)
    t = rng.uniform(0.0, 1000.0, 200)
    k = np.where(t < 400.0, B, np.where(t < 700.0, C, B))
    k[::7] = np.nan  # samples without a class do not count
    h = StabilityHistory.of(t, k)
    order = rng.permutation(t.size)
    assert StabilityHistory.of(t[order], k[order]) == h
    assert h.classes == (1, 2, 1) and 400.0 <= h.times[0] and h.times[1] >= 700.0
    assert h.agrees([100.0, 500.0, 900.0], [B, C, np.nan]) and not h.agrees([500.0], [B])
    assert StabilityHistory.of(t, np.full(t.size, np.nan)) is None


def test_a_constant_class_is_the_frame_without_stability_exactly():
    rng = np.random.default_rng(5)
    n = 50
    x, y, z = rng.uniform(1000, 9000, n), rng.uniform(1000, 9000, n), rng.uniform(-9, -5, n)
    d, u, t = rng.uniform(215, 275, n), rng.uniform(3, 5, n), np.sort(rng.uniform(0, 20000, n))
    history = StabilityHistory.of(t, np.full(n, C))
    a = _stable_frame().project(x, y, z, d, u, _stable_frame().reference(250.0, 4.0, 20000.0, history), -12.0, t,
                                np.full(n, C))
    b = _stable_frame(None).project(x, y, z, d, u, _stable_frame(None).reference(250.0, 4.0), -12.0)
    for p, q in zip(a, b):
        np.testing.assert_array_equal(p, q)


def test_merging_maps_with_a_class_change_is_commutative_and_idempotent():
    grid = Grid(0.0, 0.0, 10.0, 1000, 1000)
    frame = _stable_frame()
    rng = np.random.default_rng(6)
    a, b = (new_map(Sampling(process_noise=1e-5), grid, v, frame) for v in (0, 1))
    for k in range(120):
        t = 40.0 * k
        (a if k % 3 else b).record(t, float(rng.uniform(1500, 7000)), float(rng.uniform(4000, 6000)),
                                   float(rng.uniform(-9, -5)), (270.0 - 0.01 * k, 4.0, B if t < 2000.0 else C))
    ab, ba = a.copy(), b.copy()
    win = Window(380, 520, 150, 700)
    ab.stats(win)  # a projection (and a history) made before the merge must not change the merged map
    ab.merge(b)
    ba.merge(a)
    ba.merge(a)
    assert ab.projected().ref[2].classes == (1, 2)
    _assert_same_stats(ab, ba, win, estimators=(None,))


def test_the_mission_maps_and_the_map_at_t_map_the_class_change_alike():
    toml = SMALL.replace("vehicles = [{start = [1300.0, 1200.0], level = 1e-6}]",
                         "vehicles = [{start = [650.0, 600.0], level = 1e-5}]").replace(
        "wind = [{t = 0.0, direction = 225.0, speed = 3.0}, {t = 600.0, direction = 250.0, speed = 4.0}]",
        'wind = [{t = 0.0, direction = 225.0, speed = 3.0, stability = "B"}, {t = 30.0, direction = 226.0, '
        'speed = 3.0, stability = "C"}, {t = 600.0, direction = 250.0, speed = 4.0, stability = "C"}]').replace(
        'map_frame = "plume"', 'map_frame = "plume"\nframe_stability = true')
    scn = scenario.from_toml(toml)
    assert plume_frame(scn.replace(sampling={**scn.sampling.model_dump(), "frame_stability": False}),
                       PuffField(scn.puff)).spread is None  # off: the class is only forgotten
    mission = sim.loop.Mission(scn, PuffField(scn.puff))
    for _ in range(200):
        mission.step()
    m = mission.vehicles[0].map
    p = m.projected()
    assert p.ref[2].classes == (1, 2)  # the map learnt the change from its samples' records
    plain = dataclasses.replace(m.frame, spread=None)
    newest = m.column("t").argmax()
    x, _, z = plain.project(m.column("x"), m.column("y"), m.column("z"), m.column("wind_dir"), m.column("wind_speed"),
                            plain.reference(m.column("wind_dir")[newest], m.column("wind_speed")[newest]), m.prior_mean)
    assert (np.abs(x - p.x) + np.abs(z - p.z) > 1e-6).sum() >= 5  # the front has passed some early samples
    tl = mission.timeline
    seen = tl.in_frame(tl.samples(mission.record), m.now)
    order = np.argsort(m.column("t"), kind="stable")
    for a in "xyz":
        np.testing.assert_allclose(seen[a], getattr(p, a)[order], rtol=0, atol=1e-9)
