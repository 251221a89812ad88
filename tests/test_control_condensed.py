"""The condensed one-vehicle LP (issue 19's measured lever) has the optimum of the uncondensed one."""

import numpy as np

from nbtrack.control import MPCParams
from nbtrack.control.condensed import CondensedLP
from nbtrack.control.formulation import Models
from nbtrack.control.highs import HighsSolver


def test_condensed_lp_gives_the_optimum_and_plan_of_the_full_lp():
    params = MPCParams()
    mod = Models.build(params, sizes=(1,), fast=False).model(1)
    full = HighsSolver(mod.milp)
    cond = CondensedLP(mod.milp)
    assert cond.n_cols < mod.milp.n_cols
    rng = np.random.default_rng(7)
    for _ in range(20):
        st = np.concatenate([rng.uniform(1000, 9000, 2), rng.uniform(-10, 10, 2)])
        x0 = mod.initial_state(st[None], rng.uniform(1000, 9000, (1, 2)))
        a, b = full.solve(x0), cond.solve(x0)
        assert a.status == b.status == "optimal"
        assert abs(a.objective - b.objective) <= 1e-6 * abs(a.objective) + 1e-6
        # the states rebuilt from the inputs satisfy the dynamics: the same plan
        assert np.allclose(a.x, b.x, atol=1e-5)
