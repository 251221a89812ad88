"""Link hand-over of the agreed spanning tree (control.plan_retree; docs/control.md 'Link hand-over'):
each test tries to break the connectivity guarantee — a hand-over done break-before-make, a lost
inner vehicle of the tree, dropped plan messages during the hand-overs — and checks every link of the
agreed tree on the flown positions (and at 21 instants between steps)."""

import numpy as np
import pytest

from nbtrack.config import Control
from nbtrack.control import DistributedMPC, MPCParams, plans
from nbtrack.control.plans import PlanCoordinator, PlanRules, hand_over, spanning_tree
from nbtrack.plant import step as plant_step
from nbtrack.plume import start_positions
from nbtrack.sim.loop import Mission

from test_plans import dense, fly_checked


def spans(tree, alive) -> bool:
    """``tree`` is a spanning tree of the live vehicles."""
    live = set(np.flatnonzero(alive).tolist())
    if len(tree) != len(live) - 1 or any(i not in live or j not in live for i, j in tree):
        return False
    seen, todo = set(), [min(live)]
    while todo:
        v = todo.pop()
        seen.add(v)
        todo += [j if i == v else i for i, j in tree if v in (i, j) and (j if i == v else i) not in seen]
    return seen == live


def fly(co, states, targets, steps, alive=None, lose=None, drop=0.0, seed=0, on_step=None):
    """Fly the coordinator's team by itself; per step the longest tree link between live vehicles (m,
    Euclidean, max over 21 instants of the step) and the tree. ``lose``: {step: vehicle}."""
    rng = np.random.default_rng(seed)
    n = len(states)
    alive = np.ones(n, dtype=bool) if alive is None else alive
    longest, trees = [], []
    for t in range(steps):
        if lose and t in lose:
            alive[lose[t]] = False
        comp = [list(np.flatnonzero(alive))] if rng.random() >= drop else []
        co.deliver(comp)
        if on_step:
            on_step(co, t, states)
        seen = np.where(alive[:, None], states, [np.inf, np.inf, 0.0, 0.0])
        u, _ = co.fly(states, seen, targets, alive)
        inst = np.array([states[:, :2] + s * states[:, 2:] + 0.5 * s * s * u for s in np.linspace(0, 1, 21)])
        links = [(i, j) for i, j in co.tree if alive[i] and alive[j]]
        longest.append(max((float(np.hypot(*(inst[:, i] - inst[:, j]).T).max()) for i, j in links), default=0.0))
        trees.append(list(co.tree))
        states = np.where(alive[:, None], plant_step(states, u, 1.0), states)
    return np.array(longest), trees, states


def coordinator(starts, tree=None, **control):
    params = MPCParams(Control(plans="on", **control))
    co = PlanCoordinator(DistributedMPC(params), np.asarray(starts, dtype=float))
    if tree is not None:  # the agreed tree is whatever every vehicle holds; here set by the test
        co.tree = sorted(tree)
    return co


def test_hand_over_keeps_the_old_links_and_adds_only_short_ones():
    r = PlanRules.of(MPCParams(Control()))
    # 0 -- 1 (2950 m, an old link) and 1 -- 2 (112 m); 0 -- 2 is 2902 m: shorter than the old 0 -- 1
    p = np.array([[0.0, 0.0], [2950.0, 0.0], [2900.0, 100.0]])
    old = [(0, 1), (1, 2)]
    assert spanning_tree(p) == [(0, 2), (1, 2)]          # the plain tree of today's positions swaps 0 -- 1 ...
    assert hand_over(old, p, np.ones(3, bool), r.R_a) == old   # ... for a long new link: refused
    # a shorter new link replaces a longer old one
    q = np.array([[0.0, 0.0], [2950.0, 0.0], [2000.0, 0.0]])
    assert hand_over(old, q, np.ones(3, bool), r.R_a) == [(0, 2), (1, 2)]
    # a loss: the survivors' old links plus short pairs; lost vehicles take no link
    alive = np.array([True, False, True])
    assert hand_over(old, q, alive, r.R_a) == [(0, 2)]
    assert hand_over(old, p, alive, r.R_a) == []          # 2902 m >= R_a: cannot re-connect (split)
    # any team: the result spans the live vehicles whenever the old tree did
    rng = np.random.default_rng(3)
    for _ in range(20):
        pts = rng.uniform(0, 6000, (9, 2))
        tree = spanning_tree(pts)
        moved = pts + rng.uniform(-800, 800, pts.shape)
        new = hand_over(tree, moved, np.ones(9, bool), r.R_a)
        assert spans(new, np.ones(9, bool))
        d = np.hypot(*(moved[:, None] - moved[None]).transpose(2, 0, 1))
        assert all((i, j) in tree or d[i, j] < r.R_a for i, j in new)


def test_a_start_link_beyond_d_com_in_the_plans_norm_is_warned():
    # 2995 m along a face normal of the 16-gon is 3053 m in its norm: the link's rows can never hold
    params = MPCParams(Control())
    assert plans.gauge(np.array([2995.0, 0.0])) > 3000.0
    w = plans.start_warnings(params, np.array([[0.0, 0.0], [2995.0, 0.0]]))
    assert len(w) == 1 and "16-gon norm" in w[0] and "2995 m" in w[0]
    assert plans.start_warnings(params, np.array([[0.0, 0.0], [2940.0, 0.0]])) == []
    fall = coordinator(np.array([[1000.0, 5000.0], [3995.0, 5000.0]]))   # and they do fall back, at rest
    fly(fall, np.array([[1000.0, 5000.0, 0, 0], [3995.0, 5000.0, 0, 0]]), np.array([[1000.0, 5000.0], [3995.0, 5000.0]]), 3)
    assert fall.counts["plan_fallbacks"] == fall.counts["bound_steps"] == 6


def crossing():
    """A and D pass B and C, flying apart: 1 = B (0, 0) and 2 = C (2995, 0) at rest, the long link
    B -- C; 0 = A from (200, 400) to -x, 3 = D from (2795, 400) to +x (free: nobody within R_h); tree A-B, B-C, C-D (m, from
    (1500, 5000) in the work area)."""
    starts = np.array([[200.0, 400.0], [0.0, 0.0], [2995.0, 0.0], [2795.0, 400.0]]) + [1500.0, 5000.0]
    states = np.hstack([starts, np.zeros((4, 2))])
    targets = np.array([[-1400.0, 400.0], [0.0, 0.0], [2995.0, 0.0], [8400.0, 400.0]]) + [1500.0, 5000.0]
    return starts, states, targets


def test_a_break_before_make_hand_over_would_break_the_tree():
    """Swapping the long B -- C for A -- D (shorter at that step, and shorter than B -- C since the
    start) at once, when A -- D is >= 2975 m long and
    growing: A and D's plans already run apart beyond d_com, so the new link's rows are infeasible, the fallbacks fly the plans and A -- D ends beyond d_com. The hand-over rule keeps
    B -- C once A -- D is longer than R_a, and every link within d_com."""
    starts, states, targets = crossing()
    tree = [(0, 1), (1, 2), (2, 3)]
    # (B and C start 2995 m apart, beyond their rows' limit in the 16-gon's norm: they stay at rest on
    # their fallbacks, which keeps B -- C at 2995 m)
    fixed, _, _ = fly(coordinator(starts, tree, plan_retree=0), states, targets, 85)
    assert fixed.max() <= 3000.0 + 1e-6                    # the fixed tree holds
    swapped = []

    def break_before_make(co, t, s):
        if not swapped and 2975.0 <= s[3, 0] - s[0, 0] < 2995.0:   # A -- D still the shorter cross link
            co.tree = sorted([(0, 1), (0, 3), (2, 3)])
            swapped.append(t)

    broken, _, _ = fly(coordinator(starts, tree, plan_retree=0), states, targets, 85, on_step=break_before_make)
    assert swapped, "the cross links never swapped: the scenario does not test the hand-over"
    assert broken.max() > 3020.0                           # the swapped tree has a link beyond d_com (3033 m)
    ours = coordinator(starts, tree, plan_retree=1)         # a hand-over at every step
    longest, trees, _ = fly(ours, states, targets, 85)
    assert ours.counts["tree_hand_overs"] >= 1              # (A -- D joins while it is short)
    assert longest.max() <= 3000.0 + 1e-6                   # every link stays within d_com


@pytest.mark.parametrize("drop", [0.0, 0.5])
def test_a_lost_inner_vehicle_is_bridged_when_its_neighbours_are_close_enough(drop):
    # chain 0 -- 1 -- 2 (1300 m links); 1 is lost at step 3; 0 and 2 (2600 m < R_a) fly apart
    starts = np.array([[0.0, 0.0], [1300.0, 0.0], [2600.0, 0.0]]) + [3700.0, 5000.0]
    states = np.hstack([starts, np.zeros((3, 2))])
    targets = np.array([[-3600.0, 0.0], [1300.0, 0.0], [6000.0, 0.0]]) + [3700.0, 5000.0]
    co = coordinator(starts)
    assert co.tree == [(0, 1), (1, 2)]
    longest, trees, end = fly(co, states, targets, 60, lose={3: 1}, drop=drop, seed=5)
    assert trees[3] == [(0, 2)]                             # re-connected at the loss step
    assert longest.max() <= 3000.0 + 1e-6                   # the new link holds while they pull apart
    assert np.hypot(*(end[0, :2] - end[2, :2])) > 2900.0    # (they did pull it to its limit)
    assert co.counts["tree_split_steps"] == 0 and co.counts["tree_hand_overs"] == 1


def test_a_loss_that_cannot_be_bridged_is_counted_and_retried():
    # 0 -- 1 -- 2 with 1450 m links: after 1's loss 0 and 2 are 2900 m apart (>= R_a): split
    starts = np.array([[0.0, 0.0], [1450.0, 0.0], [2900.0, 0.0]]) + [3500.0, 5000.0]
    states = np.hstack([starts, np.zeros((3, 2))])
    targets = np.array([[1000.0, 0.0], [1450.0, 0.0], [1900.0, 0.0]]) + [3500.0, 5000.0]  # they fly towards each other
    co = coordinator(starts)
    _, trees, _ = fly(co, states, targets, 40, lose={2: 1})
    assert trees[2] == []                                   # split at the loss (not guaranteed) ...
    assert co.counts["tree_split_steps"] >= 1
    assert trees[-1] == [(0, 2)]                            # ... and re-connected once they are close


def test_mission_hand_overs_with_an_inner_loss_and_drops_keep_a_spanning_tree(field):
    # 8 vehicles, hand-overs every 4 steps, 30 % drops, an inner vehicle of the start tree lost
    starts = start_positions(8, spacing=30.0)
    tree = spanning_tree(starts)
    deg = np.bincount(np.array(tree).ravel(), minlength=8)
    inner = int(np.argmax(deg))
    assert deg[inner] >= 2
    scn = dense(seconds=20.0, plan_retree=4,
                faults={"message_drop": 0.3, "vehicle_loss": [{"vehicle": inner, "at": 6.0}]})
    m = Mission(scn, field)
    co = m.pilot.plans
    for _ in range(scn.steps):
        m.step()
        assert spans(co.tree, m.alive), (m.k, co.tree)
    assert co.counts["tree_hand_overs"] >= 1 and co.counts["tree_split_steps"] == 0
    assert m.record.connected[: m.record.done].all()
    # the collision guarantee holds with the hand-overs (the plans checked after every step)
    fly_checked(scn, field)


def test_resumed_mission_across_hand_overs_flies_the_same(field):
    scn = dense(8, 20.0, cold_start_steps=10, plan_retree=3,
                faults={"message_drop": 0.3, "vehicle_loss": [{"vehicle": 2, "at": 4.0}]})
    a = Mission(scn, field)
    for _ in range(20):
        a.step()
    b = Mission(scn, field)
    for _ in range(10):
        b.step()
    c = Mission(scn, field)
    c.load_state(b.state_dict())
    assert c.pilot.plans.tree == b.pilot.plans.tree
    for _ in range(10):
        c.step()
    assert np.array_equal(a.record.trajectory[:20], c.record.trajectory[:20], equal_nan=True)
    assert a.pilot.plans.tree == c.pilot.plans.tree


@pytest.fixture(scope="module")
def field():
    from nbtrack.plume import default_plume
    return default_plume()
