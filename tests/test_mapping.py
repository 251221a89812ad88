"""The probabilistic map: information-form Kalman update, impact-area weights, merging, sharing."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from nbtrack.errors import InputError
from nbtrack.grid import Grid
from nbtrack.mapping import (
    Exchange,
    ImpactAreaEstimator,
    ProbabilisticMap,
    Sample,
    Window,
    comm_components,
    decay_kernel,
    gaussian_kernel,
    literal_kernel,
    sample_id,
)

GRID = Grid.from_extent(0.0, 1000.0, 0.0, 1000.0, 10.0)
SIGMA2 = 1e-4


def new_map(vehicle=0, kernel=None):
    est = ImpactAreaEstimator(kernel or literal_kernel(9, 0.1))
    return ProbabilisticMap(GRID, vehicle, sigma2=SIGMA2, floor=1e-12, estimator=est)


def cell_stats(m, x, y):
    w = Window.around(GRID, x, y, 0.0)
    s = m.stats(w)
    return float(s.mean[0, 0]), float(s.var[0, 0])


def kalman(z, sigma2):
    """The textbook scalar Kalman filter of a static state started at variance infinity."""
    mean, var = z[0], sigma2
    for zk in z[1:]:
        gain = var / (var + sigma2)
        mean, var = mean + gain * (zk - mean), (1 - gain) * var
    return mean, var


def test_unsampled_cell_is_the_prior():
    m = new_map()
    mean, var = cell_stats(m, 505.0, 505.0)
    assert mean == -12.0 and var == math.inf


def test_repeated_samples_of_one_cell_match_the_kalman_filter_and_the_closed_form():
    rng = np.random.default_rng(3)
    z = -6.0 + 0.01 * rng.standard_normal(25)
    m = new_map()
    for k, zk in enumerate(z):
        m.record(float(k), 505.0, 505.0, float(zk))
    mean, var = cell_stats(m, 505.0, 505.0)
    k_mean, k_var = kalman(z, SIGMA2)
    assert mean == pytest.approx(k_mean, abs=1e-12) and var == pytest.approx(k_var, rel=1e-12)
    assert mean == pytest.approx(z.mean(), abs=1e-12) and var == pytest.approx(SIGMA2 / z.size, rel=1e-12)


def test_literal_impact_area_weights_sampled_cell_one_others_r_i_and_nothing_outside():
    m = new_map()
    m.record(0.0, 505.0, 505.0, -6.0)
    s = m.stats(Window.around(GRID, 505.0, 505.0, 120.0))  # +-12 cells around the sample
    precision = s.precision * SIGMA2  # = the weight
    expected = np.zeros((25, 25))
    expected[3:22, 3:22] = 0.1  # +-9 cells = +-90 m (eq. 14)
    expected[12, 12] = 1.0
    np.testing.assert_allclose(precision, expected, atol=1e-15)
    inside = expected > 0
    np.testing.assert_allclose(s.mean[inside], -6.0, rtol=1e-14)
    assert np.all(s.mean[~inside] == -12.0)
    assert np.all(np.isinf(s.var[~inside]))


def test_two_samples_combine_by_weight():
    m = new_map()
    m.record(0.0, 505.0, 505.0, -6.0)
    m.record(1.0, 555.0, 505.0, -7.0)  # 5 cells east
    mean, var = cell_stats(m, 505.0, 505.0)
    assert mean == pytest.approx((-6.0 - 0.7) / 1.1) and var == pytest.approx(SIGMA2 / 1.1)


@pytest.mark.parametrize("kernel", [decay_kernel(9, 0.1), gaussian_kernel(9, 0.1)])
def test_other_weightings_are_one_at_the_sample_and_r_i_at_the_range(kernel):
    table = kernel.table()
    assert table[9, 9] == pytest.approx(1.0)
    assert table[9, 18] == pytest.approx(0.1) and table[0, 9] == pytest.approx(0.1)
    assert np.all(table <= 1.0 + 1e-12) and np.all(table > 0)


def test_stats_are_the_same_inside_a_large_window_and_a_small_one():
    rng = np.random.default_rng(0)
    m = new_map()
    for k in range(200):
        m.record(float(k), *rng.uniform(0, 1000, 2), float(rng.normal(-6, 1)))
    big = m.stats(Window(0, 100, 0, 100))
    small = m.stats(Window(40, 60, 30, 45))
    np.testing.assert_allclose(small.mean, big.mean[40:60, 30:45], rtol=0, atol=1e-12)
    np.testing.assert_allclose(small.precision, big.precision[40:60, 30:45], rtol=1e-12)


def test_sample_outside_area_and_bad_parameters_are_input_errors():
    m = new_map()
    with pytest.raises(InputError):
        m.record(0.0, -5.0, 10.0, -6.0)
    with pytest.raises(InputError):
        ProbabilisticMap(GRID, sigma2=0.0)


def test_memory_does_not_depend_on_area():
    huge = Grid.from_extent(0.0, 1e6, 0.0, 1e6, 10.0)  # 1000 km: 1e10 cells
    m = ProbabilisticMap(huge)
    m.record(0.0, 5e5, 5e5, -6.0)
    s = m.stats(Window.around(huge, 5e5, 5e5, 90.0))
    assert s.mean.shape == (19, 19) and s.mean[9, 9] == -6.0


# --- merging: a union of sample ids -------------------------------------------------------
samples = st.lists(
    st.builds(
        Sample,
        id=st.integers(0, 40),
        vehicle=st.integers(0, 2),
        t=st.floats(0, 100),
        x=st.floats(0, 999),
        y=st.floats(0, 999),
        z=st.floats(-12, -3),
    ),
    max_size=15,
    unique_by=lambda s: s.id,
)


def map_of(records):
    m = new_map()
    for r in records:
        m.add(r)
    return m


def merged(*maps):
    out = new_map()
    for m in maps:
        out.merge(m)
    return out


def same(a, b):
    """Same samples (same id -> same record: the generator may give one id two records) and stats."""
    assert a.ids == b.ids
    w = Window(0, 100, 0, 100)
    sa, sb = a.stats(w), b.stats(w)
    assert np.array_equal(sa.precision, sb.precision) and np.array_equal(sa.mean, sb.mean)
    for v in set(a.column("vehicle").tolist()):  # where each teammate was last seen, whatever the order
        assert a.last_seen(v) == b.last_seen(v)


def consistent(*lists):
    """Drop records whose id another list uses for a different record (ids are unique by contract)."""
    by_id = {}
    for lst in lists:
        for r in lst:
            by_id.setdefault(r.id, r)
    return [[r for r in lst if by_id[r.id] == r] for lst in lists]


@settings(max_examples=40, deadline=None)
@given(samples, samples, samples)
def test_merge_is_commutative_associative_idempotent(a, b, c):
    a, b, c = consistent(a, b, c)
    ma, mb, mc = map_of(a), map_of(b), map_of(c)
    same(merged(ma, mb), merged(mb, ma))
    same(merged(merged(ma, mb), mc), merged(ma, merged(mb, mc)))
    twice = merged(ma, mb)
    assert twice.merge(mb) == 0 and twice.merge(twice) == 0
    same(twice, merged(ma, mb))
    assert len(merged(ma, mb)) == len({r.id for r in a} | {r.id for r in b})


def test_record_ids_are_unique_across_vehicles():
    a, b = new_map(0), new_map(1)
    ia, ib = a.record(0.0, 5.0, 5.0, -6.0), b.record(0.0, 5.0, 5.0, -6.0)
    assert ia == sample_id(0, 0) and ib == sample_id(1, 0) and ia != ib
    a.merge(b)
    assert len(a) == 2


# --- sharing over the communication graph -------------------------------------------------
def test_components_are_multi_hop():
    pos = np.array([[0.0, 0.0], [3500.0, 0.0], [7000.0, 0.0], [20000.0, 0.0]])
    assert comm_components(pos, 4000.0) == [[0, 1, 2], [3]]


def test_exchange_relays_over_hops_and_only_inside_components():
    big = Grid.from_extent(0.0, 30000.0, 0.0, 1000.0, 10.0)
    maps = [ProbabilisticMap(big, v) for v in range(4)]
    ex = Exchange(maps)
    pos = np.array([[0.0, 500.0], [3500.0, 500.0], [7000.0, 500.0], [20000.0, 500.0]])
    for v, m in enumerate(maps):
        m.record(0.0, pos[v, 0] + 5, 505.0, -6.0 - v)
    ex.share(pos)
    assert [len(m) for m in maps] == [3, 3, 3, 1]
    maps[0].record(1.0, 15.0, 505.0, -6.5)
    ex.share(pos)
    assert maps[2].ids == maps[0].ids and len(maps[2]) == 4
    pos[3] = (10000.0, 500.0)  # vehicle 3 joins through vehicle 2
    ex.share(pos)
    assert all(m.ids == maps[0].ids for m in maps) and len(maps[3]) == 5
    assert ex.share(pos) == [[0, 1, 2, 3]] and all(len(m) == 5 for m in maps)


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.lists(st.sampled_from([0.0, 3500.0, 7000.0, 20000.0]), min_size=4, max_size=4),
                          st.lists(st.booleans(), min_size=4, max_size=4)), min_size=1, max_size=12))
def test_exchange_equals_union_over_components_whatever_the_history(history):
    big = Grid.from_extent(0.0, 30000.0, 0.0, 1000.0, 10.0)
    maps = [ProbabilisticMap(big, v) for v in range(4)]
    ex = Exchange(maps)
    truth = [set() for _ in maps]
    for t, (xs, records) in enumerate(history):
        for v, rec in enumerate(records):
            if rec:
                truth[v].add(maps[v].record(float(t), 5.0 + 10 * v, 505.0, -6.0))
        pos = np.column_stack([xs, np.full(4, 500.0)])
        for comp in ex.share(pos):
            union = set().union(*(truth[i] for i in comp))
            for i in comp:
                truth[i] = set(union)
        assert [m.ids for m in maps] == [frozenset(s) for s in truth]


def test_last_seen_is_the_newest_sample_of_that_vehicle_whatever_the_arrival_order():
    m = ProbabilisticMap(GRID, 0)
    assert m.last_seen(1) is None
    m.add(Sample(sample_id(1, 1), 1, 20.0, 300.0, 400.0, -7.0))
    m.add(Sample(sample_id(1, 0), 1, 10.0, 100.0, 200.0, -7.0))  # older, arrives later
    m.record(30.0, 50.0, 60.0, -8.0)
    assert m.last_seen(1) == (20.0, 300.0, 400.0)
    assert m.last_seen(0) == (30.0, 50.0, 60.0)
    assert m.copy().last_seen(1) == (20.0, 300.0, 400.0)
