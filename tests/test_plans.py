"""Communicated plans (control.plans, docs/control.md 'Safety by construction'): each test tries to
break one assumption of the safety argument (dropped plans, failed solves, a lost vehicle, a pair
started inside d_col + delta) and checks the guarantee on the flown trajectories and on the plans."""

import numpy as np
import pytest

from nbtrack import scenario
from nbtrack.config import Control
from nbtrack.control import DistributedMPC, MPCParams, plans
from nbtrack.control.plans import PlanBook, PlanCoordinator, PlanRules, extend, gauge, spanning_tree
from nbtrack.control.result import SolveResult
from nbtrack.errors import InputError
from nbtrack.plant import step as plant_step
from nbtrack.plume import default_plume, start_positions
from nbtrack.sim.loop import Mission


@pytest.fixture(scope="module")
def field():
    return default_plume()


def dense(n=8, seconds=20.0, mode="auto", faults=None, seed=1, **control):
    base = scenario.paper_scenario()
    veh = [{"start": tuple(p), "level": 1e-6} for p in start_positions(n, spacing=30.0)]
    return base.replace(vehicles=veh, duration=seconds, seed=seed, output={"progress": False},
                        sampling={**base.sampling.model_dump(), "strategy": "track-nospread"},
                        control={**base.control.model_dump(), "plans": mode, **control},
                        faults=faults or {})


def fly_checked(scn, fld, steps=None):
    """Fly ``scn`` step by step; after every step check the invariant on the communicated plans
    (every live pair >= d_col_at_steps apart at every instant of the horizon and after) and return
    the mission."""
    m = Mission(scn, fld)
    co = m.pilot.plans
    assert co is not None
    d = scn.control.d_col_at_steps
    for _ in range(scn.steps if steps is None else steps):
        m.step()
        live = np.flatnonzero(m.alive)
        # every vehicle's own last plan at the instants after this step (a lost one's: its last, at rest)
        own = np.array([co.book.at(j, j, co.k - 1)[0] for j in range(co.n)])  # (n, L, 2)
        lost = np.flatnonzero(~m.alive)
        for a in range(co.n):
            for b in range(a + 1, co.n):
                if a in lost and b in lost:
                    continue
                if a in live or b in live:
                    gap = np.hypot(*(own[a] - own[b]).T).min()
                    assert gap >= d - 1e-6, (m.k, a, b, gap)
    return m


def assert_safe(m, scn):
    rec = m.record
    assert np.nanmin(rec.min_pair_between_steps[: rec.done]) >= scn.control.d_col - 1e-6
    assert rec.connected[: rec.done].all()


def test_dense_team_keeps_its_plans_apart_and_d_col_between_steps(field):
    scn = dense()
    m = fly_checked(scn, field)
    assert_safe(m, scn)
    assert m.pilot.plans.counts["bound_steps"] > 0  # the rules were in force
    moved = np.hypot(*(m.state[:, :2] - start_positions(8, spacing=30.0)).T)
    assert np.median(moved) > 30.0  # and the team flew (no deadlock)


def test_dropped_plan_messages_keep_the_guarantee(field):
    scn = dense(faults={"message_drop": 0.7})
    m = Mission(scn, field)
    co = m.pilot.plans
    ages = []
    for _ in range(scn.steps):
        m.step()
        held = co.book.held
        ages.append(int((co.k - 1 - held[~np.eye(co.n, dtype=bool)]).max()))
    assert max(ages) >= 2  # some vehicle flew with a stale plan of another
    assert_safe(m, scn)
    m2 = fly_checked(dense(seconds=15.0, faults={"message_drop": 0.7}, seed=2), field)
    assert_safe(m2, m2.scenario)


def test_failed_solves_fall_back_to_the_communicated_plan(field, monkeypatch):
    rng = np.random.default_rng(7)
    real_once, real_lp = plans.solve_once, plans.BoundLP.solve

    def flaky_once(*a, **k):
        if rng.random() < 0.3:
            return SolveResult("error: injected", False, float("nan"), None, 0.0)
        return real_once(*a, **k)

    def flaky_lp(self, *a, **k):
        if rng.random() < 0.3:
            return "error: injected", None, float("nan")
        return real_lp(self, *a, **k)

    monkeypatch.setattr(plans, "solve_once", flaky_once)
    monkeypatch.setattr(plans.BoundLP, "solve", flaky_lp)
    scn = dense()
    m = fly_checked(scn, field)
    assert m.record.fallbacks > 10
    assert_safe(m, scn)


def test_a_lost_vehicle_is_honoured_at_the_end_of_its_last_plan(field):
    scn = dense(seconds=25.0, faults={"vehicle_loss": [{"vehicle": 5, "at": 8.0}]})
    m = fly_checked(scn, field)
    co = m.pilot.plans
    rest = co.book.versions[5][co.book.held[0, 5]][-1]
    traj = m.record.trajectory[: m.record.done]
    later = traj[9:, [v for v in range(8) if v != 5], :2]
    assert np.hypot(*(later - rest).transpose(2, 0, 1)).min() >= scn.control.d_col_at_steps - 1e-6
    assert_safe(m, scn)


def test_a_pair_started_inside_d_col_plus_delta_parts_and_passes():
    # two vehicles 24 m apart (d_col_at_steps = 23.1 m < 24 m < 23.1 + delta), each target behind the other
    params = MPCParams(Control(plans="on"))
    mpc = DistributedMPC(params)
    states = np.array([[5000.0, 5000.0, 0, 0], [5024.0, 5000.0, 0, 0]])
    targets = np.array([[5300.0, 5000.0], [4700.0, 5000.0]])
    co = PlanCoordinator(mpc, states[:, :2])
    alive = np.ones(2, dtype=bool)
    low = np.inf
    for _ in range(120):
        co.deliver([[0, 1]])
        u, infos = co.fly(states, states, targets, alive)
        pos = np.array([states[:, :2] + t * states[:, 2:] + 0.5 * t * t * u for t in np.linspace(0, 1, 21)])
        low = min(low, float(np.hypot(*(pos[:, 0] - pos[:, 1]).T).min()))
        states = plant_step(states, u, 1.0)
    assert low >= params.control.d_col - 1e-6
    assert states[0, 0] > 5100 and states[1, 0] < 4900  # they passed each other


def fly_pressed(n=5, steps=60):
    """``n`` vehicles in a row 30 m apart, all sent to the middle one's start: they press together."""
    params = MPCParams(Control(plans="on"))
    states = np.array([[5000.0 + 30.0 * i, 5000.0, 0, 0] for i in range(n)])
    targets = np.tile(states[n // 2, :2], (n, 1))
    co = PlanCoordinator(DistributedMPC(params), states[:, :2])
    alive, low, iu = np.ones(n, dtype=bool), np.inf, np.triu_indices(n, 1)
    for _ in range(steps):
        co.deliver([list(range(n))])
        u, _ = co.fly(states, states, targets, alive)
        pos = np.array([states[:, :2] + t * states[:, 2:] + 0.5 * t * t * u for t in np.linspace(0, 1, 21)])
        d = np.hypot(*(pos[:, :, None] - pos[:, None, :]).transpose(3, 0, 1, 2))
        low = min(low, float(d[:, iu[0], iu[1]].min()))
        states = plant_step(states, u, 1.0)
    return co, states, low, params


def test_vehicles_pressed_together_keep_solving():
    # with every plan known fresh, the shifted own plan meets the pair's plane rows, so pressing never
    # makes a solve infeasible (rounded inputs put pressed pairs inside the row: 160 of 300 fell back)
    co, states, low, params = fly_pressed()
    assert co.counts["bound_steps"] == 300 and co.counts["plan_fallbacks"] == 0
    assert low >= params.control.d_col - 1e-6
    gaps = np.hypot(*np.diff(states[:, :2], axis=0).T)
    assert gaps.max() < params.control.d_col_at_steps + 1.0  # packed to their limit, not held apart by margins


def test_the_shifted_own_plan_meets_every_pair_row(field, monkeypatch):
    # rule 3a's recursive feasibility, on a dense mission with 30 % drops (pairs with a stale plan use the
    # margin rule): the own last plan meets every pair row, step after step
    seen = []
    real = PlanCoordinator._keeps

    def checked(self, v, own, *a):
        keeps = real(self, v, own, *a)
        pair = keeps.take(keeps.shared)
        seen.extend(pair.vehicle.tolist())
        assert self._check(own, own, pair), (self.k, v, pair.vehicle)
        return keeps

    monkeypatch.setattr(PlanCoordinator, "_keeps", checked)
    scn = dense(n=8, seconds=20.0, faults={"message_drop": 0.3})
    m = fly_checked(scn, field)
    assert len(seen) > 100
    assert_safe(m, scn)


def test_a_pair_shares_one_plane():
    params = MPCParams(Control(plans="on"))
    co = PlanCoordinator(DistributedMPC(params), np.array([[0.0, 0.0], [17.3, 21.1]]))
    rng = np.random.default_rng(3)
    a, b = rng.normal(size=(co.rules.L, 2)) * 3, rng.normal(size=(co.rules.L, 2)) * 3 + [17.3, 21.1]
    yes, no = np.array([True]), np.array([False])
    (ka,), (kb,) = co._pair_keeps(0, [1], a, b[None], yes, no), co._pair_keeps(1, [0], b, a[None], yes, no)
    assert np.array_equal(ka.centre, kb.centre) and np.array_equal(ka.normal, -kb.normal)
    assert co._check(a, a, ka) and co._check(b, b, kb)   # each current plan is on its side
    gap = np.einsum("kd,kd->k", ka.normal[0], a - b)
    assert np.all(gap >= params.control.d_col_at_steps)


def test_rules_drift_tail_and_limits():
    params = MPCParams(Control())
    r = PlanRules.of(params)
    assert r.K == 4 and r.L == 9
    assert r.deltas[0] == pytest.approx(0.25 * params.control.a_face)
    assert r.deltas[-1] == params.control.plan_delta
    assert np.allclose(r.drift(1), r.deltas)
    assert r.drift(2)[0] == pytest.approx(r.deltas[0] + r.deltas[1])
    assert r.drift(3)[-1] == pytest.approx(3 * r.deltas[-1])
    st = np.array([0.0, 0.0, 6.0, 3.0])
    u = np.array([[0.5, -0.5]] * params.control.horizon)  # ends at 8.5 m/s, inside the speed polygon
    ext, pos = extend(st, u, r)
    s = st[None]
    for a in ext:
        s = plant_step(s, a, 1.0)
        assert np.hypot(*a) <= params.control.a_max + 1e-9
    assert np.allclose(s[0, 2:], 0.0, atol=1e-12) and np.allclose(s[0, :2], pos[-1])
    w = np.array([[3.0, 4.0], [-1.0, 0.0]])
    assert np.all(gauge(w) >= np.hypot(*w.T)) and np.all(gauge(w) <= np.hypot(*w.T) / np.cos(np.pi / 16) + 1e-12)
    with pytest.raises(InputError, match="control.d_com"):
        PlanRules.of(MPCParams(Control(d_com=400.0), comm_range=4000.0))


def test_book_relays_the_newest_plan_and_round_trips():
    book = PlanBook(np.array([[0.0, 0], [100, 0], [200, 0]]), 3)
    book.publish(0, 4, np.ones((3, 2)))
    book.deliver([[1, 2]])
    assert book.held[1, 0] == -1
    book.deliver([[0, 1]])
    assert book.held[1, 0] == 4 and book.held[2, 0] == -1
    book.deliver([[1, 2]])  # relayed by 1
    assert book.held[2, 0] == 4 and set(book.versions[0]) == {4}
    other = PlanBook(np.zeros((3, 2)), 3)
    other.load_state(book.state_dict())
    assert np.array_equal(other.held, book.held) and np.array_equal(other.versions[0][4], book.versions[0][4])
    assert spanning_tree(np.array([[0.0, 0], [10, 0], [25, 0]])) == [(0, 1), (1, 2)]


def test_default_scheme_by_team_size(field):
    paper = scenario.paper_scenario()
    assert Mission(paper, field).pilot.plans is None           # the paper's team of 3: the paper's scheme
    assert not plans.active(MPCParams(Control()), 3) and plans.active(MPCParams(Control()), 4)
    assert plans.active(MPCParams(Control(plans="on")), 2)
    assert not plans.active(MPCParams(Control(plans="off")), 24)


def test_resumed_mission_flies_the_same(field):
    scn = dense(8, 24.0, cold_start_steps=12, faults={"message_drop": 0.3})
    a = Mission(scn, field)
    for _ in range(24):
        a.step()
    b = Mission(scn, field)
    for _ in range(12):
        b.step()
    c = Mission(scn, field)
    c.load_state(b.state_dict())
    for _ in range(12):
        c.step()
    assert np.array_equal(a.record.trajectory[:24], c.record.trajectory[:24], equal_nan=True)


def test_starts_that_break_the_base_case_are_warned():
    params = MPCParams(Control())
    starts = np.array([[0.0, 0.0], [10.0, 0.0], [40.0, 0.0], [3500.0, 0.0]])
    w = plans.start_warnings(params, starts)
    assert any("1 pairs start closer" in x and "vehicles 0 and 1" in x for x in w)
    assert any("spanning tree" in x for x in w)
    assert plans.start_warnings(params, start_positions(8, spacing=30.0)) == []
