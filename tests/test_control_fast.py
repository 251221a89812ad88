"""The fast formulation reaches the paper formulation's optimum (issue 7, item 2)."""

from __future__ import annotations

import numpy as np
import pytest

from nbtrack.config import Control
from nbtrack.control import MPCParams
from nbtrack.control.backend import solve_once
from nbtrack.control.fast import FastFormulation, pair_bounds, prune
from nbtrack.control.formulation import Models, PaperFormulation
from nbtrack.control.situations import KINDS, random_situation
from nbtrack.control.subsystem import directions, pairs
from nbtrack.plant import step as double_integrator_step

# the paper's model as printed (faces at d_com, d_col at the steps only); the time limit is
# generous: the tests assert optima, the machine is shared
P = MPCParams(Control(formulation="paper", com_polygon="paper", collision_margin="none", time_limit=30.0))
C = P.control
MODELS = Models.build(P, fast=True)  # paper models and fast templates of sizes 1..3


def with_(params: MPCParams, **control) -> MPCParams:
    """``params`` with some control fields changed."""
    return MPCParams(Control(**{**params.control.model_dump(), **control}), params.area, params.comm_range)


def _tolerance(obj: float, params: MPCParams = P, n: int = 3) -> float:
    """Allowed objective difference: solver gap plus the paper's epsilon band (eqs. 6, 10,
    12 forbid projections within eps of a threshold; the fast form does not), priced at
    q_z per metre for each vehicle and step."""
    c = params.control
    return 1e-6 * abs(obj) + c.q_z * c.eps * c.horizon * n


@pytest.fixture(scope="module")
def forms():
    return (PaperFormulation(MODELS, 3), FastFormulation(MODELS, 3, decompose=False),
            FastFormulation(MODELS, 3, decompose=True), MODELS.model(3))


def _cases(count: int, seed: int):
    for kind in KINDS:
        rng = np.random.default_rng([seed, KINDS.index(kind)])
        for i in range(count):
            yield kind, i, random_situation(kind, rng, P)


def _paper_objective_with_first_input(model, st, tg, own, u0) -> float:
    """Optimum of the paper's MILP with vehicle ``own``'s first input fixed to ``u0``."""
    m = model.milp
    lb, ub = m.bounds_for(model.initial_state(st, tg))
    lb[m.u_cols[0, 2 * own:2 * own + 2]] = u0
    ub[m.u_cols[0, 2 * own:2 * own + 2]] = u0
    res = solve_once(m, lb, ub, 30.0, C.mip_rel_gap)
    assert res.optimal, res.status
    return res.objective


def _check(forms, st, tg):
    paper, whole, parts, model = forms
    rp, _ = paper.solve(st, tg)
    rw, _ = whole.solve(st, tg)
    assert rp.optimal and rw.optimal
    assert abs(rp.objective - rw.objective) <= _tolerance(rp.objective), (rp.objective, rw.objective)
    for own in range(3):  # the input "fast" applies is optimal for the paper's problem
        rf, u = parts.solve(st, tg, own)
        assert rf.optimal
        fixed = _paper_objective_with_first_input(model, st, tg, own, u[0])
        assert fixed <= rp.objective + _tolerance(rp.objective), (own, fixed, rp.objective)


@pytest.mark.parametrize("kind,i,case", list(_cases(8, 0)), ids=lambda v: str(v) if not isinstance(v, tuple) else "")
def test_fast_equals_paper(forms, kind, i, case):
    _check(forms, *case)


@pytest.mark.slow
@pytest.mark.parametrize("kind,i,case", list(_cases(25, 1)), ids=lambda v: str(v) if not isinstance(v, tuple) else "")
def test_fast_equals_paper_many(forms, kind, i, case):
    _check(forms, *case)


def test_reach_bounds_hold_for_paper_plans(forms):
    """Every projection of a paper plan lies inside the reach bounds used for pruning."""
    paper = forms[0]
    s, c = directions(C.n_gamma)
    for kind, _, (st, tg) in _cases(3, 2):
        res, _ = paper.solve(st, tg)
        plan = paper.last_plan
        L, U = pair_bounds(st, P)
        for q, (i, j) in enumerate(pairs(3)):
            w = plan.states[:-1, i, :2] - plan.states[:-1, j, :2]
            proj = w[:, :1] * s + w[:, 1:2] * c
            assert np.all(proj >= L[:, q] - 1e-6) and np.all(proj <= U[:, q] + 1e-6), kind


def test_fast_closed_loop_head_on_keeps_d_col():
    from nbtrack.control import DistributedMPC, polygonal_norm

    params = with_(P, formulation="fast")
    mpc = DistributedMPC(params)
    st = np.array([[5000., 5000, 0, 0], [5040, 5000, 0, 0]])
    tg = np.array([[5300., 5000], [4740, 5000]])
    dmin = np.inf
    for _ in range(30):
        u, infos = mpc.step(st, tg)
        assert not any(i.fallback for i in infos)
        st = double_integrator_step(st, u, params.control.sample_time)
        dmin = min(dmin, polygonal_norm(st[0, :2] - st[1, :2], params.control.n_gamma))
    assert dmin >= params.control.d_col
    assert st[0, 0] > 5200 and st[1, 0] < 4840


def test_quick_alone_test_agrees_with_pruning():
    """Whenever the cheap test says the own vehicle is alone, full pruning agrees."""
    form = FastFormulation(MODELS, 3)
    rng = np.random.default_rng(7)
    hits = 0
    for _ in range(300):
        kind = KINDS[rng.integers(3)]
        st, _ = random_situation(kind, rng, P)
        st[:, :2] += rng.uniform(-400, 400, size=(3, 2)) * rng.integers(0, 2)
        for own in range(3):
            if form._clearly_alone(st, own):
                hits += 1
                assert form._component(prune(st, P), own) == [own]
    assert hits > 50


@pytest.mark.parametrize("kind", KINDS)
def test_fast_plans_satisfy_dynamics_limits_and_conditions(forms, kind):
    """Fast plans obey the dynamics and limits, and their binaries (implied from the
    positions) match the conditions of eqs. 4, 7, 8; a fast plan never collides."""
    whole = forms[1]
    rng = np.random.default_rng([3, KINDS.index(kind)])
    for _ in range(4):
        st, tg = random_situation(kind, rng, P)
        res, _ = whole.solve(st, tg)
        plan = whole.last_plan
        assert res.optimal
        for k in range(C.horizon):
            np.testing.assert_allclose(double_integrator_step(plan.states[k], plan.inputs[k], C.sample_time),
                                       plan.states[k + 1], atol=1e-6)
        assert np.all(np.hypot(*plan.inputs.reshape(-1, 2).T) <= C.a_max + 1e-6)
        assert np.all(np.hypot(*plan.states[1:, :, 2:].reshape(-1, 2).T) <= C.v_max + 1e-6)
        assert np.all(plan.b_col == 0)
        # objective = q_z sum d + q_delta (violations) + q_u |u|, recomputed from the plan
        from nbtrack.control import polygonal_norm
        d = polygonal_norm(plan.states[:C.horizon, :, :2] - tg[None], C.n_gamma)
        cost = (C.q_z * d.sum() + C.q_delta * (plan.b_com.sum() + plan.b_col.sum())
                + C.q_u * np.abs(plan.inputs).sum())
        assert abs(cost - res.objective) <= 1e-6 * abs(res.objective) + 1e-3


def test_pruning_subset_equals_pruning_the_subset():
    """Cutting a pruning down to a component gives what pruning those vehicles alone gives."""
    rng = np.random.default_rng(11)
    for kind in KINDS:
        for _ in range(5):
            st, _ = random_situation(kind, rng, P)
            full = prune(st, P)
            for vehicles in ([0, 1], [0, 2], [1, 2]):
                sub, alone = full.subset(vehicles, 3), prune(st[vehicles], P)
                for name in ("com_keep", "com_one", "colg_keep", "colg_one", "col_keep", "col_one", "L", "U"):
                    np.testing.assert_array_equal(getattr(sub, name), getattr(alone, name), err_msg=name)


def test_one_vehicles_shared_lps_give_fresh_optima_across_sizes():
    """A controller's formulations of sizes 2 and 3 share its persistent LPs, which carry
    their coefficients and bounds from step to step (only changes are passed to HiGHS): over
    steps that alternate sizes and kinds, every optimum equals a fresh formulation's."""
    from nbtrack.control.mpc import VehicleController

    fast = with_(P, formulation="fast")
    models = Models.build(fast)
    ctrl = VehicleController(fast, models)
    rng = np.random.default_rng(21)
    for i in range(24):
        n = 2 + i % 2
        st, tg = random_situation(KINDS[rng.integers(3)], rng, fast, n=n)
        _, info = ctrl.control(st, tg, 0)
        fresh, _ = FastFormulation(models, n).solve(st, tg, 0)
        assert info.status == "optimal" and fresh.optimal
        assert abs(info.objective - fresh.objective) <= 1e-6 * abs(fresh.objective) + 1e-6
