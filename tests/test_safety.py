"""Separation between the sample instants: the between-steps margin keeps d_col at all times."""

import numpy as np
import pytest

from nbtrack import metrics
from nbtrack.config import Control, between_steps_d_col
from nbtrack.control import DistributedMPC, MPCParams
from nbtrack.plant import step as double_integrator_step


def closed_loop_min_distance(params: MPCParams, states, targets, steps=40) -> float:
    mpc = DistributedMPC(params)
    low = np.inf
    for _ in range(steps):
        u, _ = mpc.step(states, targets)
        T = params.control.sample_time
        low = min(low, metrics.min_distance_between_steps(states[:, :2], states[:, 2:], u, T, 50))
        states = double_integrator_step(states, u, T)
    return low


@pytest.mark.parametrize("offset", [0.0, 5.0, 15.0])
def test_crossing_vehicles_keep_d_col_between_steps(offset):
    # two vehicles at full speed on crossing courses, each target behind the other
    states = np.array([[0.0, 0.0, 10.0, 0.0], [120.0, offset, -10.0, 0.0]])
    targets = np.array([[400.0, offset], [-300.0, 0.0]])
    d = between_steps_d_col(20.0, 10.0, 3.0, 1.0)
    assert d == pytest.approx(np.hypot(20, 10) + 0.75)
    # the scenario's default: the MILP keeps the between-steps margin d at the steps
    params = MPCParams(Control(formulation="fast", collision_margin="between-steps", d_col=20.0))
    assert params.control.d_col_at_steps == pytest.approx(d)
    low = closed_loop_min_distance(params, states, targets)
    assert low >= 20.0 - 1e-6
