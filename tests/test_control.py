"""Tests of the MLD model and the distributed MPC on their solutions (issue 5)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nbtrack.config import Control
from nbtrack.control import (DistributedMPC, MPCParams, build_subsystem_model, paper_counts,
                             polygonal_norm, select_subsystem)
from nbtrack.control.formulation import Models, PaperFormulation
from nbtrack.control.subsystem import directions, pairs
from nbtrack.errors import InputError
from nbtrack.plant import step as double_integrator_step

TOL = 1e-6
# the paper's model as printed (faces at d_com, d_col at the steps only); the time limit is
# generous: the tests assert optima, the machine is shared
P = MPCParams(Control(formulation="paper", com_polygon="paper", collision_margin="none", time_limit=30.0))
C = P.control


def with_(params: MPCParams, **control) -> MPCParams:
    """``params`` with some control fields changed."""
    return MPCParams(Control(**{**params.control.model_dump(), **control}), params.area, params.comm_range)

# three situations: (states (n, 4), targets (n, 2))
TYPICAL = (np.array([[3000., 3000, 4, 1], [3600, 3300, 0, -3], [2800, 3900, -2, 2]]),
           np.array([[3100., 2900], [3700, 3350], [2700, 4000]]))
NEAR_COLLISION = (np.array([[5000., 5000, 5, 0], [5040, 5000, -5, 0], [5000, 5200, 0, 0]]),
                  np.array([[5200., 5000], [4800, 5000], [4000, 5200]]))
CONNECTIVITY = (np.array([[2000., 5000, -8, 0], [4950, 5000, 8, 0], [3500, 5100, 0, 0]]),
                np.array([[500., 5000], [6500, 5000], [3500, 5100]]))
SITUATIONS = {"typical": TYPICAL, "near_collision": NEAR_COLLISION, "connectivity": CONNECTIVITY}


@pytest.fixture(scope="module")
def solved():
    """Plans of the three situations with the paper formulation."""
    out = {}
    for name, (st, tg) in SITUATIONS.items():
        form = PaperFormulation(Models.build(P), len(st))
        res, _ = form.solve(st, tg)
        assert res.optimal, (name, res.status)
        out[name] = (st, tg, form.last_plan, res)
    return out


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("n_gamma", [4, 8])
def test_counts_equal_paper_formula(n, n_gamma):
    params = MPCParams(Control(n_gamma=n_gamma, n_max=n))
    c = build_subsystem_model(n, params).counts()
    ineq, binaries = paper_counts(n, n_gamma)
    assert c["ineq_per_step"] == ineq == n * n_gamma + 4 * n_gamma * math.comb(n, 2) + 2 * math.comb(n, 2)
    assert c["binaries_per_step"] == binaries == math.comb(n, 2) * (2 * n_gamma + 1)
    assert c["n_binaries"] == params.control.horizon * binaries


@pytest.mark.parametrize("name", list(SITUATIONS))
def test_solution_satisfies_dynamics_and_limits(solved, name):
    st, tg, plan, _ = solved[name]
    np.testing.assert_allclose(plan.states[0], st, atol=TOL)
    for k in range(C.horizon):
        np.testing.assert_allclose(double_integrator_step(plan.states[k], plan.inputs[k], C.sample_time),
                                   plan.states[k + 1], atol=TOL)
    assert np.all(np.hypot(*plan.inputs.reshape(-1, 2).T) <= C.a_max + TOL)
    assert np.all(np.hypot(*plan.states[1:, :, 2:].reshape(-1, 2).T) <= C.v_max + TOL)
    pos = plan.states[1:, :, :2]
    assert np.all(pos[..., 0] >= P.area.xmin - TOL) and np.all(pos[..., 0] <= P.area.xmax + TOL)
    assert np.all(pos[..., 1] >= P.area.ymin - TOL) and np.all(pos[..., 1] <= P.area.ymax + TOL)
    # d_vs is the polygonal distance of eq. 3 at the optimum
    dist = polygonal_norm(plan.states[:C.horizon, :, :2] - tg[None], C.n_gamma)
    np.testing.assert_allclose(plan.d, dist, atol=1e-5)


@pytest.mark.parametrize("name", list(SITUATIONS))
def test_binaries_follow_their_conditions(solved, name):
    st, _, plan, _ = solved[name]
    s, c = directions(C.n_gamma)
    tol = 1e-4  # m; Big-M (~14 km) times HiGHS's integrality tolerance
    for k in range(C.horizon):
        for p, (i, j) in enumerate(pairs(len(st))):
            w = plan.states[k, i, :2] - plan.states[k, j, :2]
            proj = w[0] * s + w[1] * c
            g1, g2 = proj - C.d_com, proj - C.d_col
            # eq. 4: b_com = 0 <=> g1 <= 0 ; eq. 7: b_col^g = 1 <=> g2 <= 0
            assert np.all((plan.b_com[k, p] == 0) == (g1 <= tol)), (k, p, g1)
            assert np.all((plan.b_col_g[k, p] == 1) == (g2 <= tol)), (k, p, g2)
            # eq. 8: b_col = 1 <=> all b_col^g = 1
            assert (plan.b_col[k, p] == 1) == bool(np.all(plan.b_col_g[k, p] == 1))


def test_near_collision_plan_keeps_distance(solved):
    _, _, plan, res = solved["near_collision"]
    assert np.all(plan.b_col == 0) and np.all(plan.b_com == 0)
    d = polygonal_norm(plan.states[:, 0, :2] - plan.states[:, 1, :2], C.n_gamma)
    assert np.all(d[1:] > C.d_col)


def _closed_loop(states, targets, steps, params=P):
    mpc = DistributedMPC(params)
    traj, infos = [states], []
    for _ in range(steps):
        u, info = mpc.step(states, targets)
        states = double_integrator_step(states, u, params.control.sample_time)
        traj.append(states)
        infos += info
    return np.array(traj), infos


def test_head_on_closed_loop_never_below_d_col():
    st = np.array([[5000., 5000, 0, 0], [5040, 5000, 0, 0]])
    tg = np.array([[5300., 5000], [4740, 5000]])  # each target behind the other vehicle
    traj, infos = _closed_loop(st, tg, 30)
    d = polygonal_norm(traj[:, 0, :2] - traj[:, 1, :2], C.n_gamma)
    assert d.min() >= C.d_col, d.min()
    assert not any(i.fallback for i in infos)
    # they did pass each other and approach their targets
    assert traj[-1, 0, 0] > 5200 and traj[-1, 1, 0] < 4840


def test_target_pulling_away_keeps_pair_within_d_com():
    st = np.array([[5000., 5000, 0, 0], [7900, 5000, 0, 0]])
    tg = np.array([[5000., 5000], [9500, 5000]])  # vehicle 1 pulled beyond d_com
    traj, infos = _closed_loop(st, tg, 25)
    d = polygonal_norm(traj[:, 1, :2] - traj[:, 0, :2], C.n_gamma)
    assert d.max() <= C.d_com + 1e-5, d.max()
    assert d.max() > C.d_com - 5.0  # it went as far as allowed
    assert not any(i.fallback for i in infos)


@pytest.mark.parametrize("formulation", ["paper", "fast"])
def test_time_limit_falls_back_without_raising(formulation):
    params = with_(P, time_limit=1e-6, formulation=formulation)
    mpc = DistributedMPC(params)
    st, tg = NEAR_COLLISION
    u, infos = mpc.step(st, tg)
    for v, info in enumerate(infos):
        assert info.fallback and info.fallback_reason.startswith("brake")
        assert math.isnan(info.objective) and info.status != "optimal"
    assert np.all(np.hypot(*u.T) <= params.control.a_max + TOL)
    nxt = double_integrator_step(st, u, params.control.sample_time)
    assert np.all(np.hypot(*nxt[:, 2:].T) <= np.hypot(*st[:, 2:].T) + TOL)  # braking


@pytest.mark.parametrize("formulation", ["paper", "fast"])
def test_impossible_state_falls_back_to_shifted_plan_then_brake(formulation):
    mpc = DistributedMPC(with_(P, formulation=formulation))
    st, tg = TYPICAL
    u_ok, info = mpc.control(0, st, tg)
    assert not info.fallback
    bad = double_integrator_step(st, np.zeros((3, 2)), C.sample_time)
    bad[0, :2] = [-500.0, -500.0]  # outside the work area: no feasible plan
    u, info = mpc.control(0, bad, tg)
    assert info.fallback and info.fallback_reason.startswith("shifted plan")
    assert info.status == "infeasible"
    fast = st.copy()
    fast[0, 2:] = [60.0, 0.0]  # far above v_max: infeasible, shifted plan inadmissible
    u, info = mpc.control(0, fast, tg)
    assert info.fallback and info.fallback_reason.startswith("brake")
    assert np.hypot(*u) <= C.a_max + TOL and u[0] < 0


def test_subsystem_selection_nearest_within_range():
    pos = np.array([[0., 0], [3000, 0], [100, 0], [5000, 0], [0, 200]])
    np.testing.assert_array_equal(select_subsystem(0, pos, 4000, 3), [0, 2, 4])
    np.testing.assert_array_equal(select_subsystem(3, pos, 4000, 3), [3, 1])
    np.testing.assert_array_equal(select_subsystem(0, pos, 4000, 1), [0])


def test_control_uses_only_reachable_vehicles():
    mpc = DistributedMPC(P)
    st = np.array([[1000., 1000, 0, 0], [1500, 1000, 0, 0], [9000, 9000, 0, 0]])
    tg = np.array([[1100., 1000], [1600, 1000], [9100, 9000]])
    _, infos = mpc.step(st, tg)
    assert [i.vehicles for i in infos] == [(0, 1), (1, 0), (2,)]
    assert [i.n_binaries for i in infos] == [C.horizon * 17, C.horizon * 17, 0]


def test_double_integrator_step():
    out = double_integrator_step(np.array([[1., 2, 3, 4]]), np.array([[1., -2]]), 2.0)
    np.testing.assert_allclose(out, [[1 + 6 + 2, 2 + 8 - 4, 5, 0]])


@pytest.mark.parametrize("make,field", [
    (lambda: MPCParams(comm_range=0.0), "comm_range"),
    (lambda: MPCParams(comm_range=float("inf")), "comm_range"),
    (lambda: MPCParams(Control(d_com=3500.0), comm_range=3000.0), "control.d_com"),
    (lambda: MPCParams.from_overrides({"horizon": 0}), "horizon"),
    (lambda: MPCParams.from_overrides({"formulation": "best"}), "formulation"),
    (lambda: MPCParams.from_overrides({"eps": 1.5}), "eps"),
    (lambda: MPCParams.from_overrides({"N": 5}), "N"),
    (lambda: MPCParams.from_overrides({"d_col": 5000.0}), "control.d_col"),
    (lambda: MPCParams.from_overrides({"comm_range": -1.0}), "comm_range"),
])
def test_params_validation_names_field(make, field):
    with pytest.raises(InputError) as exc:
        make()
    assert exc.value.field == field


def test_params_compose_the_scenario_section():
    from nbtrack.grid import Bounds
    from nbtrack.scenario import paper_scenario
    from nbtrack.sim.loop import mpc_params

    scn = paper_scenario()
    p = MPCParams(scn.control, Bounds(0.0, 10_000.0, 0.0, 10_000.0), scn.comm_range)
    assert p.control is scn.control and p.control.d_col_at_steps > p.control.d_col
    assert MPCParams() == MPCParams(Control(), Bounds(), 4000.0)

    class _Grid:
        bounds = Bounds(0.0, 10_000.0, 0.0, 10_000.0)

    class _Field:
        grid = _Grid()

    assert mpc_params(scn, _Field()) == p


def _state_doc(st, tg):
    return {"vehicles": [{"x": s[0], "y": s[1], "vx": s[2], "vy": s[3], "target": list(t)}
                         for s, t in zip(st.tolist(), tg.tolist())],
            "params": {"time_limit": 30.0}}


# a pair beyond d_com already at k = 0: the fast form fixes binaries to 1 (objective offset)
APART = (np.array([[2000., 5000, -5, 0], [5100, 5000, 5, 0]]),
         np.array([[1500., 5000], [6000, 5000]]))


@pytest.mark.parametrize("formulation", ["paper", "fast"])
@pytest.mark.parametrize("name", list(SITUATIONS) + ["apart"])
def test_milp_export_resolves_with_scip(tmp_path, capsys, name, formulation):
    pyscipopt = pytest.importorskip("pyscipopt")
    from nbtrack.cli import main

    st, tg = SITUATIONS.get(name, APART)
    state = tmp_path / "state.json"
    state.write_text(json.dumps(_state_doc(st, tg)))
    out = tmp_path / "step.mps"
    assert main(["milp-export", str(state), "--out", str(out), "--formulation", formulation]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1  # exactly one JSON line
    summary = json.loads(lines[0])
    assert summary["status"] == "optimal" and out.exists()
    assert summary["formulation"] == formulation
    m = pyscipopt.Model()
    m.hideOutput()
    m.readProblem(str(out))
    m.optimize()
    assert m.getStatus() == "optimal"
    assert abs(m.getObjVal() - summary["objective"]) <= 1e-6 * abs(summary["objective"])


def test_milp_export_bad_state_is_input_error(tmp_path, capsys):
    from nbtrack.cli import main

    state = tmp_path / "state.json"
    state.write_text(json.dumps({"vehicles": [{"x": 1, "y": 2}]}))
    assert main(["milp-export", str(state), "--out", str(tmp_path / "s.mps")]) == 2
    assert "vehicles[0]" in capsys.readouterr().err


@pytest.mark.parametrize("formulation", ["paper", "fast"])
def test_d_com_inner_keeps_euclidean_distance(formulation):
    params = with_(P, com_polygon="inscribed", formulation=formulation)
    e = np.array([np.sin(np.pi / 8), np.cos(np.pi / 8)])  # towards a vertex of the polygon
    st = np.array([[5000., 5000, 0, 0], [*(5000 + 2600 * e), 0, 0]])
    tg = np.array([[5000., 5000], 5000 + 4500 * e])  # pulled away
    traj, infos = _closed_loop(st, tg, 40, params)
    d = np.hypot(*(traj[:, 1, :2] - traj[:, 0, :2]).T)
    assert d.max() <= params.control.d_com + 1e-5 and d.max() > params.control.d_com - 50.0
    assert not any(i.fallback for i in infos)
