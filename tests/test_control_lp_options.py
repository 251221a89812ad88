"""The controller's persistent LPs with their HiGHS options keep the LP's optimum, and the
own inputs read straight from a solution are the decoded plan's (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

from nbtrack.control import MPCParams
from nbtrack.control.fast import ALONE_LP_OPTIONS, FastFormulation
from nbtrack.control.formulation import Models
from nbtrack.control.highs import HighsSolver, new_highs
from nbtrack.control.mpc import quantise
from nbtrack.control.situations import random_situation
from nbtrack.plant import step as double_integrator_step

P = MPCParams()
MODELS = Models.build(P, sizes=(1, 2, 3), fast=True)


def _closed_loop_states(steps: int, seed: int):
    """One vehicle flown by its own plans towards targets that jump every 10 steps."""
    rng = np.random.default_rng(seed)
    lp = HighsSolver(MODELS.model(1).milp, 30.0, P.control.mip_rel_gap)
    model = MODELS.model(1)
    st, _ = random_situation("typical", rng, P, n=1)
    tg = st[:, :2] + rng.uniform(-400, 400, (1, 2))
    for k in range(steps):
        if k % 10 == 0:
            tg = st[:, :2] + rng.uniform(-400, 400, (1, 2))
        yield st.copy(), tg.copy()
        res = lp.solve(model.initial_state(st, tg))
        u = quantise(model.own_inputs(res.x, 0))[0]
        st = double_integrator_step(st, u, P.control.sample_time)


def test_the_alone_lp_options_keep_the_optimum_and_the_applied_input():
    model = MODELS.model(1)
    m = model.milp
    plain = HighsSolver(m, 30.0, P.control.mip_rel_gap)
    tuned = HighsSolver(m, 30.0, P.control.mip_rel_gap, options=ALONE_LP_OPTIONS)
    for st, tg in _closed_loop_states(150, seed=3):
        x0 = model.initial_state(st, tg)
        a, b = plain.solve(x0), tuned.solve(x0)
        assert a.optimal and b.optimal
        assert b.objective == pytest.approx(a.objective, rel=1e-9, abs=1e-9)
        # the tuned solution is feasible to HiGHS's primal feasibility tolerance (1e-7): the rows
        # (the dynamics and limits) and the bounds hold
        lb, ub = m.bounds_for(x0)
        rows = m.A @ b.x
        assert np.all(rows >= m.row_lb - 1e-7) and np.all(rows <= m.row_ub + 1e-7)
        assert np.all(b.x >= lb - 1e-7) and np.all(b.x <= ub + 1e-7)
        assert np.array_equal(quantise(model.own_inputs(a.x, 0)), quantise(model.own_inputs(b.x, 0)))


def test_an_option_highs_does_not_know_is_an_error():
    with pytest.raises(ValueError, match="no_such_option"):
        new_highs(options={"no_such_option": 1})
    with pytest.raises(ValueError, match="presolve"):
        new_highs(options={"presolve": "sometimes"})


@pytest.mark.parametrize("n", [1, 2, 3])
def test_own_inputs_are_the_decoded_plans(n):
    model = MODELS.model(n)
    sol = np.random.default_rng(n).normal(size=model.milp.n_cols)
    plan = model.decode(sol)
    for own in range(n):
        assert np.array_equal(model.own_inputs(sol, own), plan.inputs[:, own, :])


@pytest.mark.parametrize("kind", ["typical", "near_collision"])
def test_the_last_plan_read_after_a_solve_is_the_applied_plan(kind):
    form = FastFormulation(MODELS, 3)
    st, tg = random_situation(kind, np.random.default_rng(7), P)
    for own in range(3):
        res, u = form.solve(st, tg, own)
        assert res.has_solution
        # the plan covers the vehicles solved together (the own vehicle's component)
        solved = list(form.last_vehicles)
        assert np.array_equal(form.last_plan.inputs[:, solved.index(own), :], u)
        assert np.array_equal(form.last_plan.states[0], st[solved])
