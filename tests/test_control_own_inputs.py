"""The own inputs read straight from a solution are the decoded plan's, and the plan decoded
when read after a solve is the one the step applied (issue 19)."""

from __future__ import annotations

import numpy as np
import pytest

from nbtrack.control import MPCParams
from nbtrack.control.fast import FastFormulation
from nbtrack.control.formulation import Models, PaperFormulation
from nbtrack.control.situations import random_situation

P = MPCParams()
MODELS = Models.build(P, sizes=(1, 2, 3), fast=True)


@pytest.mark.parametrize("n", [1, 2, 3])
def test_own_inputs_are_the_decoded_plans(n):
    model = MODELS.model(n)
    sol = np.random.default_rng(n).normal(size=model.milp.n_cols)
    plan = model.decode(sol)
    for own in range(n):
        assert np.array_equal(model.own_inputs(sol, own), plan.inputs[:, own, :])


@pytest.mark.parametrize("kind", ["typical", "near_collision"])
def test_the_last_plan_read_after_a_solve_is_the_applied_plan(kind):
    fast, paper = FastFormulation(MODELS, 3), PaperFormulation(MODELS, 3)
    st, tg = random_situation(kind, np.random.default_rng(7), P)
    paths = set()
    for own in range(3):
        res, u = fast.solve(st, tg, own)
        assert res.has_solution
        # the plan covers the vehicles solved together (the own vehicle's component)
        solved = list(fast.last_vehicles)
        assert np.array_equal(fast.last_plan.inputs[:, solved.index(own), :], u)
        assert np.array_equal(fast.last_plan.states[0], st[solved])
        paths.add(fast.last_path.split()[0])
        res, u = paper.solve(st, tg, own)
        assert res.has_solution and np.array_equal(paper.last_plan.inputs[:, own, :], u)
    # free vehicles decouple, a near-colliding pair does not: both paths are covered
    assert ("alone" if kind == "typical" else "bnb") in paths


def test_a_step_without_a_solution_leaves_no_plan():
    form = FastFormulation(MODELS, 3)
    st, tg = random_situation("typical", np.random.default_rng(1), P)
    assert form.solve(st, tg, 0)[0].has_solution and form.last_plan is not None
    bad = st.copy()
    bad[0, 2:] = 1e3  # far above v_max: the speed limits make the step infeasible
    res, u = form.solve(bad, tg, 0)
    assert not res.has_solution and u is None and form.last_plan is None
