"""A controller step's result does not depend on the solves before it (issue 14, item 4).

The same seeded step is solved by a fresh controller and by one that first solved a series of
unrelated seeded steps (other kinds and sizes, so its persistent models hold other bases,
coefficients and bounds): the first inputs and the plans must be bitwise identical."""

from __future__ import annotations

import numpy as np
import pytest

from nbtrack.config import Control
from nbtrack.control import MPCParams, VehicleController
from nbtrack.control.formulation import Models
from nbtrack.control.situations import KINDS, random_situation

PARAMS = {f: MPCParams(Control(formulation=f, time_limit=30.0)) for f in ("paper", "fast")}
MODELS = {f: Models.build(p) for f, p in PARAMS.items()}


def _history(params: MPCParams, seed: int, steps: int = 6):
    """Unrelated seeded steps of every kind, sizes 2 and 3, each vehicle of the subsystem own once."""
    rng = np.random.default_rng([seed, 999])
    for i in range(steps):
        n = 2 + i % 2
        st, tg = random_situation(KINDS[i % 3], rng, params, n=n)
        yield st, tg, i % n


def _cases(count: int, seed: int):
    for kind in KINDS:
        rng = np.random.default_rng([seed, KINDS.index(kind)])
        for i in range(count):
            yield kind, i


@pytest.mark.parametrize("formulation", ["paper", "fast"])
@pytest.mark.parametrize("kind,i", list(_cases(3, 0)))
def test_fresh_and_warm_controllers_apply_identical_plans(formulation, kind, i):
    params, models = PARAMS[formulation], MODELS[formulation]
    rng = np.random.default_rng([0, KINDS.index(kind)])
    for _ in range(i + 1):
        st, tg = random_situation(kind, rng, params)
    own = i % 3
    fresh = VehicleController(params, models)
    u_fresh, info_fresh = fresh.control(st, tg, own)
    warm = VehicleController(params, models)
    for hst, htg, hown in _history(params, seed=10 * KINDS.index(kind) + i):
        warm.control(hst, htg, hown)
    u_warm, info_warm = warm.control(st, tg, own)
    assert info_fresh.status == info_warm.status == "optimal"
    assert not info_fresh.fallback and not info_warm.fallback
    assert u_fresh.tobytes() == u_warm.tobytes(), (u_fresh, u_warm)
    pf, pw = fresh.state_dict()["plan"], warm.state_dict()["plan"]
    assert pf.tobytes() == pw.tobytes(), np.abs(pf - pw).max()


def test_plan_is_on_the_input_grid_and_within_the_limits():
    from nbtrack.control.mpc import INPUT_QUANTUM

    params = PARAMS["fast"]
    rng = np.random.default_rng(5)
    ctrl = VehicleController(params, MODELS["fast"])
    for kind in KINDS:
        st, tg = random_situation(kind, rng, params)
        ctrl.control(st, tg, 0)
        plan = ctrl.state_dict()["plan"]
        k = plan / INPUT_QUANTUM
        assert np.array_equal(np.rint(k) * INPUT_QUANTUM, plan)
        assert np.all(np.hypot(*plan.T) <= params.control.a_max + 0.71e-6)


def test_tie_break_bound_of_the_paper_scenario():
    from nbtrack.control.subsystem import TIE_BREAK_ETA, tie_break_bound, tie_break_weights

    r = tie_break_weights(3, 5)
    assert r.shape == (5, 6) and np.all(np.abs(r) < 1) and len(np.unique(r)) == r.size
    assert TIE_BREAK_ETA * np.min(np.diff(np.sort(r.ravel()))) > 10 * 1e-7  # well above HiGHS tolerance 1e-7
    assert tie_break_bound(3, MPCParams()) == pytest.approx(1e-4 * np.abs(r).max() * 3.0 * 30)
    assert tie_break_bound(3, MPCParams()) < 0.0082
