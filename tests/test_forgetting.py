"""Maps that forget (issue 16): a sample of age a counts with variance sigma^2 + q a."""

import math

import numpy as np
import pytest

from nbtrack.config import Sampling
from nbtrack.errors import InputError
from pydantic import ValidationError

from nbtrack.grid import Grid
from nbtrack.mapping import ProbabilisticMap, Window
from nbtrack.mapping.estimate import age_weight, memory_s
from nbtrack.mapping.gradient import LocalLinearEstimator
from nbtrack.sampling import new_map

GRID = Grid(0.0, 0.0, 10.0, 40, 40)
S2 = 1e-4


def _map(q: float, vehicle: int = 0) -> ProbabilisticMap:
    return new_map(Sampling(process_noise=q), GRID, vehicle)


def test_age_weight_is_the_variance_ratio():
    assert age_weight(0.0, S2, 1e-5) == 1.0
    assert age_weight(100.0, S2, 0.0) == 1.0
    assert age_weight(100.0, S2, 1e-6) == pytest.approx(S2 / (S2 + 1e-4))
    assert age_weight(-5.0, S2, 1e-6) == 1.0  # a sample "from the future" is fresh
    assert memory_s(S2, 0.0) == math.inf
    assert memory_s(S2, 1e-5) == pytest.approx((0.0625 - S2) / 1e-5)


def test_variance_of_a_sample_regrows_with_age_in_the_paper_estimate():
    m = _map(1e-6)
    m.record(0.0, 50.0, 50.0, -7.0)
    win = Window(5, 6, 5, 6)  # the sampled cell: weight 1 in the literal impact area
    for age in (0.0, 100.0, 1000.0):
        st = m.stats(win, t_now=age)
        assert st.var[0, 0] == pytest.approx(S2 + 1e-6 * age)
        assert st.mean[0, 0] == pytest.approx(-7.0)  # a random walk has no drift: the mean stays


def test_zero_process_noise_is_the_static_map_exactly():
    a, b = _map(0.0), _map(1e-6)
    for m in (a, b):
        m.record(0.0, 50.0, 50.0, -7.0)
        m.record(500.0, 80.0, 50.0, -6.0)
    win = Window(0, 20, 0, 20)
    static = a.stats(win)
    assert a.samples_in(win).weight is None
    # at the newest sample's time, q > 0 weighs the old sample less: the mean moves towards the new one
    forgetting = b.stats(win)
    both = (static.precision > 0) & (forgetting.precision > 0)
    assert np.all(forgetting.precision[both] <= static.precision[both] + 1e-12)
    assert np.all(a.stats(win, t_now=1e6).var == static.var)  # no age effect at q = 0


def test_old_stretch_is_more_uncertain_than_a_fresh_one():
    m = _map(1e-6)
    m.record(0.0, 50.0, 50.0, -7.0)
    m.record(1800.0, 250.0, 250.0, -7.0)
    st = m.stats(Window(0, 40, 0, 40))
    assert st.var[5, 5] > st.var[25, 25]
    assert st.var[5, 5] == pytest.approx(S2 + 1e-6 * 1800.0)


def test_local_linear_fit_weights_newer_samples_more():
    m = _map(1e-5)
    m.record(0.0, 190.0, 190.0, -8.0)  # old value
    m.record(3000.0, 190.0, 190.0, -6.0)  # same cell, new value
    est = LocalLinearEstimator(10.0)
    st = m.stats(Window(19, 20, 19, 20), est)
    w_old = age_weight(3000.0, S2, 1e-5)
    assert st.mean[0, 0] == pytest.approx((w_old * -8.0 + -6.0) / (w_old + 1.0))
    static = _map(0.0)
    static.record(0.0, 190.0, 190.0, -8.0)
    static.record(3000.0, 190.0, 190.0, -6.0)
    assert static.stats(Window(19, 20, 19, 20), est).mean[0, 0] == pytest.approx(-7.0)


def test_sharing_stays_a_union_and_weights_follow_the_sample_times():
    a, b = _map(1e-6, 0), _map(1e-6, 1)
    a.record(0.0, 50.0, 50.0, -7.0)
    b.record(900.0, 70.0, 50.0, -6.5)
    ab, ba = a.copy(), b.copy()
    ab.merge(b)
    ba.merge(a)
    win = Window(0, 20, 0, 20)
    s1, s2 = ab.stats(win), ba.stats(win)
    np.testing.assert_array_equal(s1.mean, s2.mean)
    np.testing.assert_array_equal(s1.var, s2.var)
    assert ab.now == ba.now == 900.0


def test_negative_process_noise_is_refused():
    with pytest.raises(ValidationError, match="process_noise"):
        Sampling(process_noise=-1e-6)
    with pytest.raises(InputError, match="process_noise"):
        ProbabilisticMap(GRID, process_noise=float("nan"))


def test_a_sample_older_than_the_memory_is_forgotten():
    q = 1e-5
    m = _map(q)
    m.record(0.0, 50.0, 50.0, -7.0)
    win = Window(5, 6, 5, 6)
    assert np.isfinite(m.stats(win, t_now=memory_s(S2, q) - 1.0).var[0, 0])
    gone = m.stats(win, t_now=memory_s(S2, q) + 1.0)
    assert gone.var[0, 0] == np.inf and gone.mean[0, 0] == m.prior_mean  # unknown again: the prior
    est = LocalLinearEstimator(10.0)
    assert m.stats(win, est, t_now=memory_s(S2, q) + 1.0).var[0, 0] == np.inf
