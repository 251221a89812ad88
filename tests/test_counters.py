"""Honest counters (issue 17, item 3): time-limit hits counted and warned about, the branch and bound's
incumbent kept when HiGHS's MIP finds nothing better, and no infeasible paper MILP for a pair that
starts inside the eps band of eqs. 6 / 10."""

import numpy as np
import pytest

from nbtrack import scenario, sim
from nbtrack.config import Control
from nbtrack.control import DistributedMPC, MPCParams, fast
from nbtrack.control.result import SolveResult
from nbtrack.control.situations import random_situation
from nbtrack.control.subsystem import directions
from nbtrack.plume import default_plume


def pair_at(distance: float, face: int = 0, n_gamma: int = 8) -> np.ndarray:
    """Two vehicles at rest whose difference lies along face ``face``: polygonal distance ``distance``."""
    s, c = directions(n_gamma)
    p0 = np.array([5000.0, 5000.0])
    return np.array([[*p0, 0, 0], [*(p0 - distance * np.array([s[face], c[face]])), 0, 0]])


@pytest.mark.parametrize("which", ["col", "com"])
def test_a_pair_inside_the_eps_band_does_not_make_the_paper_milp_infeasible(which):
    params = MPCParams(Control(formulation="paper", time_limit=30.0))
    c = params.control
    limit = c.d_col_at_steps if which == "col" else c.d_com_face
    states = pair_at(limit + 0.5 * c.eps)
    targets = states[:, :2] + np.array([[50.0, 0.0], [-50.0, 0.0]])
    mpc = DistributedMPC(params)
    for v in (0, 1):
        _, info = mpc.control(v, states, targets)
        assert info.status == "optimal" and not info.fallback
    # outside the band nothing changes: the same rows, the same optimum as before
    states = pair_at(limit + 2 * c.eps)
    _, info = DistributedMPC(params).control(0, states, targets)
    assert info.status == "optimal"


def test_the_incumbent_is_kept_when_highs_finds_nothing_better(monkeypatch):
    params = MPCParams(Control(formulation="fast", time_limit=30.0))
    from nbtrack.control.formulation import Models
    models = Models.build(params)
    rng = np.random.default_rng(3)
    for _ in range(20):  # a near-collision step whose branch and bound needs more than 1 node
        st, tg = random_situation("near_collision", rng, params, n=2)
        ref = fast.FastFormulation(models, 2, decompose=False)
        res, _ = ref.solve(st, tg)
        if res.nodes > 2:
            break
    else:
        pytest.skip("no step with a branch and bound found")
    monkeypatch.setattr(fast, "solve_once", lambda *a, **k: SolveResult("time_limit", False, float("nan"), None, 0.0))
    f = fast.FastFormulation(models, 2, decompose=False, max_nodes=2)
    res2, u = f.solve(st, tg)
    assert "incumbent kept" in f.last_path
    assert res2.has_solution and u is not None and res2.objective >= res.objective - 1e-6


def test_time_limit_hits_are_counted_and_warned_about():
    scn = scenario.paper_scenario()
    scn = scn.replace(duration=3.0, output={"progress": False},
                      control={**scn.control.model_dump(), "time_limit": 1e-9})
    res = sim.run(scn, default_plume(), progress=False)
    hits = res.metrics["mpc"]["time_limit_hits"]
    assert hits > 0
    assert any("reached control.time_limit" in w and str(hits) in w for w in res.metrics["warnings"])
