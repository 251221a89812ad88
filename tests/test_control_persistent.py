"""A persistent HiGHS model keeps its per-solve time limit however often it is re-run."""

import numpy as np

from nbtrack.control.highs import new_highs, run_within


def test_time_limit_is_per_run_not_cumulative():
    # HiGHS accumulates run time over all runs of an instance; run_within must give each run
    # its own budget: after a run that used more time than the limit, the next still solves.
    h = new_highs(time_limit_s=0.05, mip_rel_gap=0.0)
    n = 300
    rng = np.random.default_rng(0)
    h.addVars(n, np.zeros(n), np.ones(n))
    h.changeColsCost(n, np.arange(n, dtype=np.int32), -rng.uniform(1, 2, n))
    h.changeColsIntegrality(n, np.arange(n, dtype=np.int32), np.ones(n, dtype=np.uint8))
    for _ in range(60):
        idx = rng.choice(n, 40, replace=False).astype(np.int32)
        h.addRow(-np.inf, 10.0, len(idx), idx, rng.uniform(0.5, 1.5, len(idx)))
    spent = 0.0
    while spent < 0.2:  # burn more run time than the limit, in several runs
        run_within(h, 0.05)
        spent = h.getRunTime()
    h.changeColsCost(1, np.array([0], dtype=np.int32), np.array([-1.0]))
    h.clearSolver()
    # a trivial LP relaxation-sized change: with a cumulative limit this run would stop at once
    h.changeColsIntegrality(n, np.arange(n, dtype=np.int32), np.zeros(n, dtype=np.uint8))
    run_within(h, 0.05)
    assert h.modelStatusToString(h.getModelStatus()) == "Optimal"
