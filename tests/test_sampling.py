"""The two-stage sampler, its parameters, the sampling-point bookkeeping, the sensor and the harness."""

import math

import numpy as np
from pydantic import ValidationError
import pytest

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import ImpactAreaEstimator, ProbabilisticMap, literal_kernel
from nbtrack.plume import Field
from nbtrack.sampling import (
    PointStatus,
    SamplingPoints,
    TwoStageSampler,
    make_sampler,
    measure,
    variance_score,
)
from nbtrack.config import Sampling
from nbtrack.sim.harness import HarnessConfig, fly, summarise

GRID = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
POS = (505.0, 505.0)  # centre of cell (50, 50); action area = cells 41..59 in both axes


def test_defaults_are_the_papers_and_ranges_are_checked():
    p = Sampling()
    assert (p.action_range, p.impact_range, p.n_candidates, p.lifetime, p.correlation, p.noise_variance,
            p.dwell) == (90, 90, 6, 25, 0.1, 1e-4, 1)
    for bad in (dict(action_range=0), dict(n_candidates=0), dict(n_candidates=2.5), dict(correlation=1.5),
                dict(noise_variance=-1), dict(noise_variance=0), dict(lifetime=float("inf")), dict(weighting="nope"),
                dict(action_range="far"), dict(weighting="gaussian", correlation=1.0)):
        with pytest.raises((InputError, ValidationError)):
            Sampling(**bad)


def cellwise_map():
    """A map whose cells do not inform each other (d_imp = 0), for hand-built variance patterns."""
    return ProbabilisticMap(GRID, sigma2=1e-4, estimator=ImpactAreaEstimator(literal_kernel(0, 0.1)))


def hand_built(values_once):
    """Every action-area cell sampled 3x at -9, except ``values_once`` cells (sampled once, highest variance)
    and cell (45, 45) sampled twice exactly on the level 1e-6 (lower variance: not a candidate)."""
    m = cellwise_map()
    t = 0.0
    for iy in range(41, 60):
        for ix in range(41, 60):
            x, y = GRID.centre_of(iy, ix)
            if (iy, ix) in values_once:
                reps, z = 1, values_once[(iy, ix)]
            elif (iy, ix) == (45, 45):
                reps, z = 2, -6.0
            else:
                reps, z = 3, -9.0
            for _ in range(reps):
                m.record(t, float(x), float(y), z)
                t += 1
    return m


def test_stage_one_takes_the_max_variance_cells_and_stage_two_the_level_closest():
    once = {(42, 50): -8.0, (50, 42): -7.5, (58, 58): -6.4, (47, 53): -5.0, (55, 44): -7.0, (41, 41): -9.5}
    m = hand_built(once)
    s = make_sampler("paper")
    s_cellwise = TwoStageSampler(Sampling(), variance_score, None, "paper")  # map's own estimator
    for seed in range(5):
        prop = s_cellwise.select(m, POS, 1e-6, np.random.default_rng(seed))
        w = prop.stats.window
        cands = {(w.iy0 + c // w.shape[1], w.ix0 + c % w.shape[1]) for c in prop.candidates.tolist()}
        assert cands == set(once)
        assert prop.cell == (58, 58)  # |-6.4 - (-6)| is the smallest gap among the candidates
        assert (prop.x, prop.y) == tuple(float(v) for v in GRID.centre_of(58, 58))
    assert s.name == "paper"


def test_ties_are_broken_by_the_seed_not_by_array_order():
    # three candidates tie on the level gap (+-0.2 around -6); the others are farther
    once = {(42, 50): -6.2, (50, 42): -5.8, (58, 58): -6.2, (47, 53): -5.0, (55, 44): -7.0, (41, 41): -9.5}
    m = hand_built(once)
    s = TwoStageSampler(Sampling(), variance_score, None, "paper")
    picks = {s.select(m, POS, 1e-6, np.random.default_rng(seed)).cell for seed in range(30)}
    assert picks == {(42, 50), (50, 42), (58, 58)}
    same = {s.select(m, POS, 1e-6, np.random.default_rng(7)).cell for _ in range(5)}
    assert len(same) == 1  # same seed, same pick


def test_ties_in_stage_one_are_random_on_an_empty_map():
    m = ProbabilisticMap(GRID)
    s = make_sampler("paper")
    picks = {s.propose(m, POS, 1e-6, np.random.default_rng(seed)) for seed in range(20)}
    assert len(picks) > 10
    assert all(abs(x - POS[0]) <= 90 and abs(y - POS[1]) <= 90 for x, y in picks)


@pytest.mark.parametrize("name", ["paper", "paper-decay", "paper-gaussian", "random"])
def test_every_named_sampler_proposes_a_cell_centre_in_the_action_area(name):
    m = ProbabilisticMap(GRID)
    m.record(0.0, 505.0, 505.0, -6.0)
    rng = np.random.default_rng(1)
    for _ in range(10):
        x, y = make_sampler(name).propose(m, (995.0, 5.0), 1e-6, rng)  # corner: area clipped
        assert 905 <= x <= 995 and 5 <= y <= 95 and (x - 5) % 10 == 0 and (y - 5) % 10 == 0


def test_unknown_sampler_and_bad_level_are_input_errors():
    with pytest.raises(InputError):
        make_sampler("best")
    with pytest.raises(InputError):
        make_sampler("paper").propose(ProbabilisticMap(GRID), POS, -1.0, np.random.default_rng())


# --- sampling-point bookkeeping ------------------------------------------------------------
def test_point_expires_exactly_at_its_lifetime():
    pts = SamplingPoints(GRID, t_life=25.0, n_m=1.0)
    pts.assign(505.0, 505.0, t=10.0)
    for t in range(11, 35):
        assert pts.update(100.0, 100.0, float(t)).status is PointStatus.PENDING
    ev = pts.update(100.0, 100.0, 35.0)
    assert ev.status is PointStatus.EXPIRED and ev.point.created == 10.0 and pts.point is None
    assert pts.update(100.0, 100.0, 36.0).status is PointStatus.NONE


def test_point_is_processed_after_dwelling_n_m_inside_its_cell():
    pts = SamplingPoints(GRID, t_life=25.0, n_m=1.0)
    p = pts.assign(507.0, 503.0, t=0.0)
    assert (p.x, p.y) == (505.0, 505.0)
    assert pts.update(501.0, 509.0, 1.0).status is PointStatus.PENDING  # reached (inside the cell)
    assert pts.update(300.0, 300.0, 2.0).status is PointStatus.PENDING  # left: dwell restarts
    assert pts.update(505.0, 505.0, 3.0).status is PointStatus.PENDING
    assert pts.update(509.9, 500.1, 4.0).status is PointStatus.PROCESSED
    assert pts.point is None


def test_processing_wins_over_expiry_at_the_same_step():
    pts = SamplingPoints(GRID, t_life=2.0, n_m=1.0)
    pts.assign(505.0, 505.0, t=0.0)
    pts.update(505.0, 505.0, 1.0)
    assert pts.update(505.0, 505.0, 2.0).status is PointStatus.PROCESSED


# --- sensor and harness ---------------------------------------------------------------------
def radial_field(grid=GRID, peak=1e-4, scale=150.0):
    """Concentration decaying by a decade every ``scale`` m from the area's centre."""
    gx, gy = np.meshgrid(grid.x, grid.y)
    r = np.hypot(gx - 500.0, gy - 500.0)
    return Field(grid, peak * 10.0 ** (-r / scale))


def test_measurement_is_log10_with_floor_plus_noise_of_variance_sigma2():
    f = radial_field()
    rng = np.random.default_rng(0)
    z = np.array([measure(f, 505.0, 505.0, 1e-4, 1e-12, rng) for _ in range(4000)])
    assert z.mean() == pytest.approx(math.log10(float(f.at(505.0, 505.0))), abs=1e-3)
    assert z.var() == pytest.approx(1e-4, rel=0.1)
    zero = Field(GRID, np.zeros(GRID.shape))
    assert measure(zero, 5.0, 5.0, 1e-4, 1e-12, rng) == pytest.approx(-12.0, abs=0.1)


def test_harness_flight_samples_and_reports():
    f = radial_field()
    cfg = HarnessConfig(hours=0.1, seeds=1, samplers=("paper", "random"))
    flights = [fly(f, make_sampler(n), 1e-6, (505.0, 300.0), 0, cfg, "here") for n in cfg.samplers]
    for fl in flights:
        assert fl.track.shape == (361, 2) and fl.sample_t.size > 10
        steps = np.hypot(*np.diff(fl.track, axis=0).T)
        assert steps.max() <= 10.0 + 1e-9  # never faster than v_max
        assert np.allclose(fl.sample_true_log10, np.log10(f.at(fl.sample_xy[:, 0], fl.sample_xy[:, 1])))
    rows = summarise(flights)
    assert {r["sampler"] for r in rows} == {"paper", "random"} and all(0 <= r["on_level_mean"] <= 1 for r in rows)
    again = fly(f, make_sampler("paper"), 1e-6, (505.0, 300.0), 0, cfg, "here")
    assert np.array_equal(again.track, flights[0].track)  # seeded: reproducible


def test_cli_ablate_writes_table_csv_and_pictures(tmp_path, capsys):
    from nbtrack.cli import main

    assert main(["ablate", "--samplers", "paper,best", "--out", str(tmp_path)]) == 2
    rc = main(["ablate", "--hours", "0.02", "--seeds", "1", "--samplers", "paper,random", "--out", str(tmp_path)])
    assert rc == 0
    assert "| outside | 1e-07 | paper |" in capsys.readouterr().out
    for name in ("runs.csv", "summary.csv", "summary.md", "tracks-outside.png", "tracks-inside-1e-07.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_vehicle_proposes_when_free_and_records_after_the_dwell():
    from nbtrack.sampling import new_map
    from nbtrack.sim.vehicle import Vehicle, generators

    params = Sampling()
    v = Vehicle(2, (505.0, 505.0), 1e-6, make_sampler("paper", params), new_map(params, GRID, 2), params,
                generators(0, 1)[0])
    f = radial_field()
    v.plan(0.0)
    goal = v.points.point
    v.plan(0.0)
    assert v.points.point is goal and v.proposals == 1  # kept until processed
    v.state[:2] = goal.x, goal.y
    event, z = v.measure(f, 1.0)
    assert event.status is PointStatus.PENDING and z is None
    event, z = v.measure(f, 2.0)
    assert event.status is PointStatus.PROCESSED and z is not None
    (rec,) = v.map.sample_records()
    assert (rec.vehicle, rec.t, rec.x, rec.y, rec.z) == (2, 2.0, goal.x, goal.y, z)
    v.plan(2.0)
    assert v.points.point is not goal and v.proposals == 2
